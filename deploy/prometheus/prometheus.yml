# Prometheus for a toda cluster. As shipped it scrapes a cluster on one
# machine (`toda up` or processes started by hand on loopback); for several
# nodes, edit the target files in targets/ (they are re-read on change).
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
