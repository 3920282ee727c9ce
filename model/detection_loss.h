// The CenterPoint detection loss: a CornerNet focal loss on each task's
// heatmap plus a weighted L1 loss on the box regression at the objects'
// centre cells, summed over tasks (OpenPCDet's CenterHead.get_loss).
//
// Guarantees:
//  - Focal loss: p = clamp(sigmoid(logit), 1e-4, 1 - 1e-4); a cell whose
//    target is exactly 1 is positive and adds -log(p) (1 - p)^2; every other
//    cell adds -log(1 - p) p^2 (1 - target)^4; the sum is divided by
//    max(1, number of positive cells of the batch).
//  - Regression: the predictions at each object's centre cell, in the order
//    center(2), center_z(1), dim(3), rot(2)[, vel(2)], minus the targets, in
//    absolute value, summed over objects of the batch and divided by
//    max(1, number of objects), per channel; the channels are weighted by
//    code_weights, summed, and multiplied by loc_weight.
//  - Data-parallel normalisation (LossNormalisation): the per-rank counts
//    (positive cells and objects of every task) are summed over the ranks
//    and each rank divides by max(1, global count) / world_size instead of
//    its own count. The mean of the ranks' losses, and so of their
//    gradients, is then the single-process loss of the global batch.
//  - Everything is computed in float32 (bf16 maps are upcast) with ATen ops
//    only, so the result backpropagates to the head outputs on any device
//    without a host synchronisation.
//  - Mismatched shapes, task counts or code weights throw
//    std::invalid_argument naming the task and the tensor.
#pragma once

#include <ATen/core/Tensor.h>

#include <functional>
#include <vector>

#include "model/center_targets.h"
#include "model/detector_config.h"
#include "model/head_output.h"

namespace toda::model {

// Scalar tensors, summed over the tasks.
struct DetectionLoss {
  at::Tensor total;    // cls_weight * heatmap + loc: what training backpropagates
  at::Tensor heatmap;  // the focal losses, not yet multiplied by cls_weight
  at::Tensor loc;      // the regression losses, already multiplied by code_weights and loc_weight
};

// How a data-parallel step normalises (see the guarantees above). The
// default, an empty sum_over_ranks with world_size 1, is the single-process
// loss.
struct LossNormalisation {
  // Sums a float32 tensor [2 * tasks] (positive cells per task, then objects
  // per task) over the ranks, in place; it stays on the loss's device.
  std::function<void(at::Tensor&)> sum_over_ranks;
  int world_size = 1;

  bool distributed() const { return static_cast<bool>(sum_over_ranks); }
};

// The counts detection_loss normalises by: float32 [2 * tasks], the positive
// heatmap cells (target exactly 1) of each task, then the objects of each
// task's mask, on the device of `device_of`.
at::Tensor normalisation_counts(const std::vector<TaskTargets>& targets, const at::Tensor& device_of);

// The focal loss of heatmap logits [B, C, H, W] against target [B, C, H, W],
// divided by `normaliser` (a 0-dim tensor) when given, else by max(1, the
// number of positive cells).
at::Tensor center_focal_loss(const at::Tensor& logits, const at::Tensor& target,
                             const at::Tensor& normaliser = at::Tensor());

// Per-channel L1 loss [K] of the regression map prediction [B, K, H, W]
// gathered at indices [B, M] against targets [B, M, K], over the objects of
// mask [B, M]; divided by `normaliser` when given, else by max(1, number of
// objects). No channel weights.
at::Tensor center_regression_l1(const at::Tensor& prediction, const at::Tensor& indices,
                                const at::Tensor& mask, const at::Tensor& targets,
                                const at::Tensor& normaliser = at::Tensor());

// The regression maps of one task concatenated in target order: [B, 8 or 10, H, W].
at::Tensor regression_maps(const TaskOutput& output);

// The loss of a head output against the targets of build_center_targets.
DetectionLoss detection_loss(const HeadOutput& output, const std::vector<TaskTargets>& targets,
                             const LossConfig& config, const LossNormalisation& normalisation = {});

}  // namespace toda::model
