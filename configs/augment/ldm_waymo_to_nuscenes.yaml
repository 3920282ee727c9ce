# LiDAR distribution matching alone: a Waymo scan as the nuScenes HDL-32E
# would have sampled it (the paper's D_S -> D'_S). For offline conversion
# and the docs' pictures. Input: primary = a Waymo scan.
description: LiDAR distribution matching, Waymo -> nuScenes
ops:
  - op: ldm
    source: waymo_top
    target: nuscenes_hdl32e
    mode: beam_matching
    min_points: 1
