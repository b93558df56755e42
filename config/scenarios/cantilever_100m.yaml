# Paper Sec. 4.1 / Table 4: a 100 m cylinder of radius 0.1 m clamped at its base under a
# 10 kN distributed load along X (100 N/m), no balloon, no air, no gravity. With
# E = 110 GPa the Euler-Bernoulli tip deflection w L^4 / (8 E I) would be 145 m, so this
# is a large-deflection (elastica) case; tests also run it at small loads.
extends: paper_system
name: cantilever_100m
description: 100 m clamped cylinder (D = 0.2 m) under a 10 kN distributed load along x.
duration_s: 10.0
initial_state: straight
system:
  tether:
    length_m: 100.0
    n_segments: 100
    diameter_bottom_m: 0.2
    diameter_top_m: 0.2
    anchor: clamped
  balloon: null
  bridle: null
  environment:
    air_density_kg_m3: 0.0
    gravity_m_s2: 0.0
    distributed_load_n_per_m: [100.0, 0.0, 0.0]
wind:
  applies_to: [tether]
  profile: {type: none}
