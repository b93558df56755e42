# Paper case C (Sec. 4.5, Table 5): case B plus a 10 m/s constant gust above 300 m,
# cubic STEP ramps 0-2 s up and 62-64 s down (Eq. 28, described shape).
extends: case_b
name: case_c
description: Wind profile plus a 10 m/s constant gust above 300 m from 0 to 64 s, 100 s.
wind:
  gusts:
    - {type: constant, amplitude_m_s: 10.0, t_on_s: 0.0, rise_s: 2.0, t_off_s: 62.0,
       fall_s: 2.0, z_min_m: 300.0, z_max_m: .inf, direction_deg: 0.0}
