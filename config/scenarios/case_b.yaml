# Paper case B (Sec. 4.4, Table 5): log wind profile (Eq. 26) on balloon and cable, 100 s.
extends: paper_system
name: case_b
description: Logarithmic wind profile on balloon and tether, switched on at t = 0, 100 s.
duration_s: 100.0
wind:
  applies_to: [balloon, tether]
  profile:
    type: log
    friction_velocity_m_s: 0.4186
    von_karman: 0.4
    charnock: 0.014
    reference_height_m: 10.0
    direction_deg: 0.0
