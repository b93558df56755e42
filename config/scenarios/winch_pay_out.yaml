# Case B with a ground winch (physics/winch.py, docs/MODEL.md "Winch"): from the static
# equilibrium, pay out 1 m/s from 10 s to 70 s (60 m), hold, then reel 0.5 m/s back in
# from 100 s to 220 s. Lengths are unstretched cable, anchor to confluence point.
extends: case_b
name: winch_pay_out
description: Case B from equilibrium; pay out 60 m at 1 m/s, then reel it back in at 0.5 m/s.
duration_s: 240.0
initial_state: static
winch:
  drum_radius_m: 0.5            # drum radius
  drum_inertia_kg_m2: 250.0     # drum, gear and motor: 1000 kg seen at the line
  speed_time_constant_s: 2.0    # first-order speed loop
  max_torque_n_m: 10000.0       # line force limit 20 kN (torque / radius)
  max_speed_m_s: 2.0            # line speed limit
  min_length_m: 50.0            # shortest paid-out length (the bridle at the drum)
  capacity_m: 1000.0            # cable on the drum, paid out plus stored
  brake: false                  # brake engaged at start
  schedule:                     # line speed commands [m/s], positive paying out
    - {t_start_s: 10.0, t_end_s: 70.0, speed_m_s: 1.0}
    - {t_start_s: 100.0, t_end_s: 220.0, speed_m_s: -0.5}
