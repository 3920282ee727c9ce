# CenterPoint-pillar for a Waymo-like source: OpenPCDet's Waymo
# centerpoint_pillar_1x (dynamic pillars, 0.32 m, head at full pillar
# resolution), car only and without velocity. The range is OpenPCDet's
# +-74.88 m rather than +-75.2 m so that the 468 x 468 grid divides by every
# backbone level's stride (470 does not: its levels would not line up).
# Every key is described in configs/models/README.md.
name: centerpoint_pillar_waymo
point_cloud_range: [-74.88, -74.88, -2.0, 74.88, 74.88, 4.0]

encoder:
  pillar_size: [0.32, 0.32]   # -> 468 x 468 pillars
  filters: [64, 64]
  use_absolute_xyz: true
  bn_eps: 0.001
  bn_momentum: 0.01

backbone:
  layer_nums: [3, 5, 5]
  layer_strides: [1, 2, 2]
  num_filters: [64, 128, 256]
  upsample_strides: [1, 2, 4]
  num_upsample_filters: [128, 128, 128]
  bn_eps: 0.001
  bn_momentum: 0.01

head:
  tasks: [[car]]
  shared_conv_channels: 64
  head_conv_channels: 64
  num_head_convs: 2
  with_velocity: false
  use_bias_before_norm: true
  heatmap_init_bias: -2.19
  bn_eps: 0.00001
  bn_momentum: 0.1

targets:
  out_size_factor: 1          # 468 x 468 head cells of 0.32 m
  gaussian_overlap: 0.1
  min_radius: 2
  max_objects: 500

loss:
  cls_weight: 1.0
  loc_weight: 0.25
  code_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.2, 0.2]

post_process:
  max_pre_nms: 1000
  score_threshold: 0.1
  nms_iou_threshold: 0.2
  max_post_nms: 83
  post_center_range: [-80.0, -80.0, -10.0, 80.0, 80.0, 10.0]

optimizer:
  lr: 0.003
  weight_decay: 0.01
  moms: [0.95, 0.85]
  pct_start: 0.4
  div_factor: 10
  final_div_factor: 10000
  grad_norm_clip: 10
