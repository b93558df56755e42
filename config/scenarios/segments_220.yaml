# Paper Table 6: the case B wind profile with the tether cut into 220 segments, 100 s.
extends: case_b
name: segments_220
description: Case B with 220 tether segments (Table 6).
system:
  tether:
    n_segments: 220
