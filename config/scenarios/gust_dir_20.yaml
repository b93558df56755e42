# Paper Table 8: the case C gust deflected by 20 deg in the horizontal plane.
extends: case_c
name: gust_dir_20
description: Case C with the gust deflected 20 deg from the mean wind (Table 8).
wind:
  gusts:
    - {type: constant, amplitude_m_s: 10.0, t_on_s: 0.0, rise_s: 2.0, t_off_s: 62.0,
       fall_s: 2.0, z_min_m: 300.0, z_max_m: .inf, direction_deg: 20.0}
