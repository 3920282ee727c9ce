// Gang scheduling of stage attempts onto idle workers: a stage gets all the
// trainers and augmenters it needs at once, or nothing, so a group never
// starts with a rank missing. Augmenters are paired with trainer ranks.
//
// A pure function of (pending stages in priority order, idle workers): the
// coordinator calls it after every change that can free or add a worker and
// starts the placements it returns.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "server/experiment_config.h"
#include "toda/v1/workers.pb.h"

namespace toda::server {

struct IdleWorker {
  std::string worker_id;
  v1::WorkerRole role = v1::WORKER_ROLE_UNSPECIFIED;
  std::string host;
  int gpus = 0;
};

struct PendingStage {
  std::string experiment_id;
  int generation = 0;
  StageRequirement need;
};

struct Placement {
  std::string experiment_id;
  v1::Stage stage = v1::STAGE_UNSPECIFIED;
  int generation = 0;
  std::vector<std::string> trainers;    // worker id of each rank; rank 0 first
  std::vector<std::string> augmenters;  // worker id of each augmenter index
};

struct SchedulerOptions {
  // When the oldest pending stage cannot be placed, place later ones that fit
  // (work-conserving). Off: strict first-come-first-served, so a large group
  // is never overtaken by smaller ones.
  bool backfill = true;
};

// Places pending stages, in order, on the idle workers; each worker is used
// at most once. Trainers need at least `need.gpus_per_trainer` GPUs. A group's
// ranks are packed onto as few hosts as possible (hosts with more eligible
// trainers first, then by worker id), and each augmenter is taken from the
// host of the first trainer rank it serves when one is free there.
std::vector<Placement> schedule(const std::vector<PendingStage>& pending,
                                const std::vector<IdleWorker>& idle, const SchedulerOptions& options = {});

// Which augmenter feeds which trainer rank in a group of `trainers` ranks and
// `augmenters` augmentation workers: the pairs (k mod trainers, k mod
// augmenters) for k < max(trainers, augmenters). Every rank gets at least one
// augmenter and every augmenter serves at least one rank (when augmenters >
// 0); the load differs by at most one. Returns (rank, augmenter index) pairs.
std::vector<std::pair<int, int>> augmenter_pairs(int trainers, int augmenters);

}  // namespace toda::server
