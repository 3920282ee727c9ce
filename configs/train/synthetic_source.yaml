# Source-only training on the synthetic Waymo-like source domain, sized for
# the GPU machine: centerpoint_pillar_waymo (150 m square, 0.32 m pillars)
# on the whole source domain (1000 train, 200 val frames) for 20 epochs,
# bf16 autocast on CUDA. Keys: configs/train/README.md.
model: ../models/centerpoint_pillar_waymo.yaml
train: {format: waymo, root: ../../data/synthetic/source, split: train}
val: {format: waymo, root: ../../data/synthetic/source, split: val}
augment: augment_source.yaml
min_box_points: 1
epochs: 20
batch_size: 8
seed: 0
device: cuda
bf16: true
loader_threads: 6
checkpoint_every_steps: 500
eval_every_epochs: 2
eval_batch_size: 8
progress_every_steps: 25
output_dir: ../../runs/synthetic_source
