# Paper Table 6: the case B wind profile with the tether cut into 420 segments, 100 s.
extends: case_b
name: segments_420
description: Case B with 420 tether segments (Table 6).
system:
  tether:
    n_segments: 420
