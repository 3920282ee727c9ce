#include "model/detection_loss.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/clamp.h>
#include <ATen/ops/isnan.h>
#include <ATen/ops/log.h>
#include <ATen/ops/sigmoid.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/tensor.h>
#include <ATen/ops/where.h>
#include <ATen/ops/zeros.h>

#include <stdexcept>
#include <string>

namespace toda::model {

namespace {

constexpr double kProbabilityClamp = 1e-4;

std::string shape_of(const at::Tensor& t) {
  return t.defined() ? std::string(c10::str(t.sizes())) : std::string("undefined");
}

void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

}  // namespace

at::Tensor normalisation_counts(const std::vector<TaskTargets>& targets, const at::Tensor& device_of) {
  std::vector<at::Tensor> counts;
  counts.reserve(2 * targets.size());
  for (const TaskTargets& t : targets) {
    require(t.heatmap.defined(), "normalisation_counts: a task has no heatmap target");
    counts.push_back(t.heatmap.to(device_of.device(), at::kFloat).eq(1).sum().to(at::kFloat));
  }
  for (const TaskTargets& t : targets) {
    require(t.mask.defined(), "normalisation_counts: a task has no mask");
    counts.push_back(t.mask.to(device_of.device(), at::kBool).sum().to(at::kFloat));
  }
  return at::stack(counts);
}

at::Tensor center_focal_loss(const at::Tensor& logits, const at::Tensor& target, const at::Tensor& normaliser) {
  require(logits.defined() && logits.dim() == 4, "center_focal_loss: logits must be [B, C, H, W], got " + shape_of(logits));
  require(target.defined() && target.sizes() == logits.sizes(),
          "center_focal_loss: target " + shape_of(target) + " does not match logits " + shape_of(logits));
  const at::Tensor p = at::clamp(at::sigmoid(logits.to(at::kFloat)), kProbabilityClamp, 1 - kProbabilityClamp);
  const at::Tensor gt = target.to(logits.device(), at::kFloat);
  const at::Tensor positive = gt.eq(1);
  const at::Tensor zero = at::zeros({}, p.options());
  const at::Tensor pos_loss = at::where(positive, at::log(p) * (1 - p).pow(2), zero);
  const at::Tensor neg_loss = at::where(gt.lt(1), at::log(1 - p) * p.pow(2) * (1 - gt).pow(4), zero);
  const at::Tensor num_positive =
      normaliser.defined() ? normaliser.to(p.device(), at::kFloat) : positive.sum().to(at::kFloat).clamp_min(1);
  return -(pos_loss.sum() + neg_loss.sum()) / num_positive;
}

at::Tensor center_regression_l1(const at::Tensor& prediction, const at::Tensor& indices, const at::Tensor& mask,
                                const at::Tensor& targets, const at::Tensor& normaliser) {
  require(prediction.defined() && prediction.dim() == 4,
          "center_regression_l1: prediction must be [B, K, H, W], got " + shape_of(prediction));
  const std::int64_t batch = prediction.size(0), channels = prediction.size(1);
  const std::int64_t cells = prediction.size(2) * prediction.size(3);
  require(indices.defined() && indices.dim() == 2 && indices.size(0) == batch && indices.scalar_type() == at::kLong,
          "center_regression_l1: indices must be int64 [B, M] with B = " + std::to_string(batch) + ", got " +
              shape_of(indices));
  const std::int64_t objects = indices.size(1);
  require(mask.defined() && mask.sizes() == indices.sizes(),
          "center_regression_l1: mask " + shape_of(mask) + " does not match indices " + shape_of(indices));
  require(targets.defined() && targets.dim() == 3 && targets.size(0) == batch && targets.size(1) == objects &&
              targets.size(2) == channels,
          "center_regression_l1: targets must be [B, M, K] = [" + std::to_string(batch) + ", " +
              std::to_string(objects) + ", " + std::to_string(channels) + "], got " + shape_of(targets));
  const at::Tensor flat = prediction.to(at::kFloat).reshape({batch, channels, cells});
  const at::Tensor at_centres =
      flat.gather(2, indices.to(prediction.device()).unsqueeze(1).expand({batch, channels, objects})).permute({0, 2, 1});
  const at::Tensor goal = targets.to(prediction.device(), at::kFloat);
  const at::Tensor valid = mask.to(prediction.device(), at::kBool);
  const at::Tensor used = valid.unsqueeze(2).logical_and(at::isnan(goal).logical_not());
  const at::Tensor zero = at::zeros({}, flat.options());
  const at::Tensor l1 = at::where(used, (at_centres - at::where(used, goal, zero)).abs(), zero);
  const at::Tensor num_objects =
      normaliser.defined() ? normaliser.to(flat.device(), at::kFloat) : valid.sum().to(at::kFloat).clamp_min(1);
  return l1.sum(at::IntArrayRef{0, 1}) / num_objects;
}

at::Tensor regression_maps(const TaskOutput& output) {
  std::vector<at::Tensor> maps{output.center, output.center_z, output.dim, output.rot};
  const char* names[] = {"center", "center_z", "dim", "rot"};
  const std::int64_t widths[] = {2, 1, 3, 2};
  for (int i = 0; i < 4; ++i)
    require(maps[std::size_t(i)].defined() && maps[std::size_t(i)].dim() == 4 &&
                maps[std::size_t(i)].size(1) == widths[i],
            std::string("regression_maps: ") + names[i] + " must be [B, " + std::to_string(widths[i]) +
                ", H, W], got " + shape_of(maps[std::size_t(i)]));
  if (output.vel.defined()) {
    require(output.vel.dim() == 4 && output.vel.size(1) == 2,
            "regression_maps: vel must be [B, 2, H, W], got " + shape_of(output.vel));
    maps.push_back(output.vel);
  }
  for (at::Tensor& m : maps) {
    require(m.sizes().slice(2) == maps[0].sizes().slice(2) && m.size(0) == maps[0].size(0),
            "regression_maps: the maps disagree in batch or grid size: " + shape_of(m) + " vs " + shape_of(maps[0]));
    m = m.to(at::kFloat);
  }
  return at::cat(maps, 1);
}

DetectionLoss detection_loss(const HeadOutput& output, const std::vector<TaskTargets>& targets,
                             const LossConfig& config, const LossNormalisation& normalisation) {
  require(!output.empty(), "detection_loss: the head output has no task");
  require(output.size() == targets.size(), "detection_loss: " + std::to_string(output.size()) +
                                               " task outputs but " + std::to_string(targets.size()) + " task targets");
  require(normalisation.world_size >= 1, "detection_loss: world_size must be >= 1");
  // Data parallel: every rank divides by the global counts over world_size.
  at::Tensor normalisers;
  if (normalisation.distributed()) {
    require(output[0].heatmap.defined(), "detection_loss: task 0 has no heatmap");
    at::Tensor counts = normalisation_counts(targets, output[0].heatmap);
    normalisation.sum_over_ranks(counts);
    normalisers = counts.to(output[0].heatmap.device(), at::kFloat).clamp_min(1) / normalisation.world_size;
  }
  const auto tasks = static_cast<std::int64_t>(output.size());
  DetectionLoss loss;
  for (std::size_t t = 0; t < output.size(); ++t) {
    const std::string task = "task " + std::to_string(t) + ": ";
    const at::Tensor maps = regression_maps(output[t]);
    require(std::int64_t(config.code_weights.size()) == maps.size(1),
            "detection_loss: " + task + std::to_string(config.code_weights.size()) + " code_weights for " +
                std::to_string(maps.size(1)) + " regression channels");
    require(targets[t].box_targets.defined() && targets[t].box_targets.dim() == 3 &&
                targets[t].box_targets.size(2) == maps.size(1),
            "detection_loss: " + task + "box targets " + shape_of(targets[t].box_targets) + " do not have the " +
                std::to_string(maps.size(1)) + " regression channels of the head");
    require(output[t].heatmap.defined() && maps.size(0) == output[t].heatmap.size(0) &&
                maps.sizes().slice(2) == output[t].heatmap.sizes().slice(2),
            "detection_loss: " + task + "heatmap " + shape_of(output[t].heatmap) +
                " and regression maps " + shape_of(maps) + " disagree");
    const auto index = static_cast<std::int64_t>(t);
    const at::Tensor heatmap = center_focal_loss(output[t].heatmap, targets[t].heatmap,
                                                 normalisers.defined() ? normalisers[index] : at::Tensor());
    const at::Tensor per_channel =
        center_regression_l1(maps, targets[t].indices, targets[t].mask, targets[t].box_targets,
                             normalisers.defined() ? normalisers[tasks + index] : at::Tensor());
    const at::Tensor weights =
        at::tensor(config.code_weights, at::TensorOptions().dtype(at::kDouble)).to(per_channel.device(), at::kFloat);
    const at::Tensor loc = (per_channel * weights).sum() * config.loc_weight;
    loss.heatmap = loss.heatmap.defined() ? loss.heatmap + heatmap : heatmap;
    loss.loc = loss.loc.defined() ? loss.loc + loc : loc;
  }
  loss.total = loss.heatmap * config.cls_weight + loss.loc;
  return loss;
}

}  // namespace toda::model
