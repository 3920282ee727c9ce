// SupervisedObjective: the detector's own loss L_det (CenterPoint focal
// heatmap loss + weighted L1 box regression) on the frames' boxes, taken as
// ground truth (or as pseudo-labels, which the loss treats alike). One
// model::train_step per trainer step.
//
// Reports the parts "heatmap" (focal loss, before cls_weight) and "loc"
// (weighted regression loss); total = cls_weight * heatmap + loc.
#pragma once

#include <string>

#include "worker/stages/training_objective.h"

namespace toda::stages {

struct SupervisedObjectiveOptions {
  bool bf16_autocast = true;  // on CUDA only; the CPU runs in float32
};

class SupervisedObjective : public TrainingObjective {
 public:
  explicit SupervisedObjective(SupervisedObjectiveOptions options = {}) : options_(options) {}

  std::string name() const override { return "supervised"; }
  // Throws std::invalid_argument for an empty input or second views it
  // cannot use.
  LossReport step(toda::model::CenterPointImpl& model, toda::model::OneCycleOptimizer& optimizer,
                  const StepInput& input, const StepHooks& hooks) override;

 private:
  SupervisedObjectiveOptions options_;
};

}  // namespace toda::stages
