# A small CenterPoint-pillar for CPU tests and CI demos: the same modules
# with a 64 m square range, 0.5 m pillars (128 x 128) and narrow layers, so
# that a few scans train in minutes on a laptop core. Car only.
# Every key is described in configs/models/README.md.
name: centerpoint_pillar_tiny
point_cloud_range: [-32.0, -32.0, -3.0, 32.0, 32.0, 3.0]

encoder:
  pillar_size: [0.5, 0.5]     # -> 128 x 128 pillars
  filters: [32, 32]
  use_absolute_xyz: true
  bn_eps: 0.001
  bn_momentum: 0.01

backbone:
  layer_nums: [1, 2]
  layer_strides: [2, 2]
  num_filters: [32, 64]
  upsample_strides: [1, 2]
  num_upsample_filters: [32, 32]
  bn_eps: 0.001
  bn_momentum: 0.01

head:
  tasks: [[car]]
  shared_conv_channels: 32
  head_conv_channels: 32
  num_head_convs: 2
  with_velocity: false
  use_bias_before_norm: true
  heatmap_init_bias: -2.19
  bn_eps: 0.00001
  bn_momentum: 0.1

targets:
  out_size_factor: 2          # 64 x 64 head cells of 1 m
  gaussian_overlap: 0.1
  min_radius: 2
  max_objects: 500

loss:
  cls_weight: 1.0
  loc_weight: 0.25
  code_weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.2, 0.2]

post_process:
  max_pre_nms: 500
  score_threshold: 0.1
  nms_iou_threshold: 0.2
  max_post_nms: 83
  post_center_range: [-35.0, -35.0, -10.0, 35.0, 35.0, 10.0]

optimizer:
  lr: 0.003
  weight_decay: 0.01
  moms: [0.95, 0.85]
  pct_start: 0.4
  div_factor: 10
  final_div_factor: 10000
  grad_norm_clip: 10
