# CenterPoint-pillar for a nuScenes-like target: OpenPCDet's
# cbgs_dyn_pp_centerpoint (dynamic pillars, 0.2 m, 512 x 512 BEV grid), car
# only and without velocity as in the TODA Waymo -> nuScenes setting.
# Every key is described in configs/models/README.md.
name: centerpoint_pillar_nuscenes
point_cloud_range: [-51.2, -51.2, -5.0, 51.2, 51.2, 3.0]  # unified frame, ground at z = 0

encoder:                      # module "vfe"
  pillar_size: [0.2, 0.2]     # -> 512 x 512 pillars
  filters: [64, 64]
  use_absolute_xyz: true
  bn_eps: 0.001
  bn_momentum: 0.01

backbone:                     # module "backbone_2d"
  layer_nums: [3, 5, 5]
  layer_strides: [2, 2, 2]
  num_filters: [64, 128, 256]
  upsample_strides: [0.5, 1, 2]
  num_upsample_filters: [128, 128, 128]
  bn_eps: 0.001
  bn_momentum: 0.01

head:                         # module "dense_head"
  tasks: [[car]]
  shared_conv_channels: 64
  head_conv_channels: 64
  num_head_convs: 2
  with_velocity: false
  use_bias_before_norm: true
  heatmap_init_bias: -2.19
  bn_eps: 0.00001             # OpenPCDet's CenterHead keeps PyTorch's BatchNorm2d defaults
  bn_momentum: 0.1

targets:
  out_size_factor: 4          # 128 x 128 head cells of 0.8 m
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
  post_center_range: [-61.2, -61.2, -10.0, 61.2, 61.2, 10.0]

optimizer:                    # adam_onecycle
  lr: 0.001
  weight_decay: 0.01
  moms: [0.95, 0.85]
  pct_start: 0.4
  div_factor: 10
  final_div_factor: 10000
  grad_norm_clip: 10
