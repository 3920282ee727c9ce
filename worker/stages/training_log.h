// The JSONL training log a run writes for its curves (`toda plot curve`
// reads it): one JSON object per line, flushed line by line.
//
//   {"type": "step", "stage": "train", "epoch": 0, "step": 1,
//    "loss": {"total": .., "heatmap": .., "loc": ..}, "lr": .., "beta1": ..,
//    "grad_norm": .., "samples": 4, "wall_s": 12.5}
//   {"type": "eval", "stage": "train", "epoch": 1, "step": 25, "wall_s": ..,
//    "metrics": DetectionEvaluation::to_json()}
//
// "step" counts global steps completed (1 for the first); "epoch" is the
// step's 0-based epoch for step lines and the epochs completed for eval
// lines; "wall_s" is seconds since the run first started (kept across a
// resume). Non-finite numbers are written as null.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>

#include "worker/stages/detector_evaluation.h"
#include "worker/stages/training_objective.h"

namespace toda::stages {

class TrainingLog {
 public:
  // Opens `path` (creating its folder). Without `append` the file starts
  // empty. Throws toda::data::DatasetError naming the path.
  TrainingLog(std::string path, bool append);

  void write_step(const std::string& stage, std::uint64_t epoch, std::int64_t step, const LossReport& loss,
                  double wall_seconds);
  void write_evaluation(const std::string& stage, std::uint64_t epochs_done, std::int64_t step,
                        const DetectionEvaluation& metrics, double wall_seconds);

  const std::string& path() const { return path_; }

 private:
  void write_line(const std::string& line);

  std::string path_;
  std::ofstream out_;
};

// Rewrites the log at `path` keeping only the lines with "step" <=
// `last_step` (what a resume from that step keeps); returns the largest
// "wall_s" kept (0 when none). A missing file is left missing; a line that
// is not a JSON object throws toda::data::DatasetError naming the line.
double truncate_training_log(const std::string& path, std::int64_t last_step);

}  // namespace toda::stages
