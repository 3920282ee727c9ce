#include "worker/stages/supervised_objective.h"

#include <stdexcept>
#include <string>

#include "model/detection_batch.h"
#include "model/detector_training.h"

namespace toda::stages {

LossReport SupervisedObjective::step(toda::model::CenterPointImpl& model, toda::model::OneCycleOptimizer& optimizer,
                                     const StepInput& input, const StepHooks& hooks) {
  if (input.frames.empty())
    throw std::invalid_argument("supervised objective: step " + std::to_string(input.step) + " has no frames");
  if (!input.second_views.empty())
    throw std::invalid_argument("supervised objective: step " + std::to_string(input.step) +
                                " has second views, which L_det alone does not use");
  const toda::model::DetectionBatch batch = toda::model::make_detection_batch(input.frames, model.config().class_names());
  toda::model::TrainStepOptions options;
  options.bf16_autocast = options_.bf16_autocast;
  options.after_backward = hooks.after_backward;
  options.normalisation = hooks.normalisation;
  const toda::model::TrainStepResult r = toda::model::train_step(model, optimizer, batch, options);
  LossReport report;
  report.total = r.loss.total.item<double>();
  report.parts = {{"heatmap", r.loss.heatmap.item<double>()}, {"loc", r.loss.loc.item<double>()}};
  report.samples = static_cast<std::int64_t>(input.frames.size());
  report.grad_norm = r.grad_norm.item<double>();
  report.learning_rate = r.learning_rate;
  report.beta1 = r.beta1;
  return report;
}

}  // namespace toda::stages
