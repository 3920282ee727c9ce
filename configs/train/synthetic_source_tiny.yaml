# Source-only training on the synthetic Waymo-like source domain, sized for
# a CPU: the tiny detector (64 m square, 0.5 m pillars) on the frames
# `toda synth configs/benchmarks/synthetic_waymo_to_nuscenes.yaml --domain
# source --split train,val` writes. bench/learning_run.sh runs it (and
# passes the dataset roots on the command line). Keys: configs/train/README.md.
model: ../models/centerpoint_pillar_tiny.yaml
train: {format: waymo, root: ../../data/synthetic/source, split: train}
val: {format: waymo, root: ../../data/synthetic/source, split: val}
augment: augment_source_tiny.yaml
min_box_points: 1
epochs: 12
batch_size: 4
seed: 0
device: cpu
bf16: true
loader_threads: 1
checkpoint_every_steps: 0
eval_every_epochs: 2
eval_batch_size: 4
progress_every_steps: 10
output_dir: ../../runs/synthetic_source_tiny
