# Paper Table 6: the case B wind profile with the tether cut into 320 segments, 100 s.
extends: case_b
name: segments_320
description: Case B with 320 tether segments (Table 6).
system:
  tether:
    n_segments: 320
