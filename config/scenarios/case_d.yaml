# Paper case D (Sec. 4.5, Table 5): case B plus a Gaussian gust above 300 m,
# V = 25/sqrt(2 pi) exp(-(t - 30)^2 / 2) (Eq. 29): peak 9.97 m/s at 30 s.
extends: case_b
name: case_d
description: Wind profile plus a Gaussian gust (peak 9.97 m/s at 30 s) above 300 m, 100 s.
wind:
  gusts:
    - {type: gaussian, amplitude_m_s: 9.973557, t_center_s: 30.0, sigma_s: 1.0,
       z_min_m: 300.0, z_max_m: .inf, direction_deg: 0.0}
