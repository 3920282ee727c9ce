# Prometheus for a toda cluster. As shipped it scrapes a cluster on one
# machine: `toda up` with its defaults (2 augmenters, 2 trainers) serves
# /metrics on 9464 (coordinator), 9465-9466 (augmenters) and 9467-9468
# (trainers), which is what targets/ lists; with other counts the trainers
# start at 9465 + augmenters. For several nodes, edit the target files in
# targets/ (they are re-read on change); `toda workers` prints each worker's
# metrics address.
# Check with: promtool check config deploy/prometheus/prometheus.yml
global:
  scrape_interval: 5s
  evaluation_interval: 15s

scrape_configs:
  # The coordinator: experiments by state, workers by role and state, RPCs.
  - job_name: toda-coordinator
    file_sd_configs:
      - files: [targets/coordinator.json]
  # Trainer workers: loss, samples, step time, data wait, all-reduce, GPU memory.
  - job_name: toda-trainer
    file_sd_configs:
      - files: [targets/trainers.json]
  # Augmentation workers: batches, augment time, stream bytes, queue depth.
  - job_name: toda-augmenter
    file_sd_configs:
      - files: [targets/augmenters.json]
