# Paper Table 7: the case C constant gust (10 m/s, 60 s) acting on the bottom part of the
# cable only, 0.0-300.0 m.
extends: case_c
name: gust_bottom
description: Case C gust confined to 0.0-300.0 m (Table 7, bottom part).
wind:
  gusts:
    - {type: constant, amplitude_m_s: 10.0, t_on_s: 0.0, rise_s: 2.0, t_off_s: 62.0,
       fall_s: 2.0, z_min_m: 0.0, z_max_m: 300.0, direction_deg: 0.0}
