# Paper Table 7: the case C constant gust (10 m/s, 60 s) on the upper part, 300-600 m in
# the paper, whose balloon sits at 600 m, the top of that band. Here the balloon floats at
# 625 m (600 m tether + 25 m bridle), so the band runs from 300 m to the top of the system:
# the same gust as case C (Sec. 4.5 calls case C's band 300-600 m too).
extends: case_c
name: gust_upper
description: Case C gust above 300 m, balloon included (Table 7, upper part).
wind:
  gusts:
    - {type: constant, amplitude_m_s: 10.0, t_on_s: 0.0, rise_s: 2.0, t_off_s: 62.0,
       fall_s: 2.0, z_min_m: 300.0, z_max_m: .inf, direction_deg: 0.0}
