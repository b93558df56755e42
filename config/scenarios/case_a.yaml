# Paper case A (Sec. 4.3, Table 5): steady 15 m/s on the balloon only, 155 s, from rest.
extends: paper_system
name: case_a
description: Steady 15 m/s wind on the balloon only, switched on at t = 0, 155 s.
duration_s: 155.0
wind:
  applies_to: [balloon]
  profile: {type: uniform, speed_m_s: 15.0, direction_deg: 0.0}
