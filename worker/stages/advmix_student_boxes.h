// The student's post-processed boxes of AdvMix's consistency loss, kept
// differentiable: L_cons compares the boxes the student predicts on the two
// views (score > 0.1 and rotated NMS, as the reference's post-processing),
// and its gradient must reach the student through the box values.
//
// Per frame and task, as box_decoding.h decodes them (same cells, offsets,
// centre formula, exp sizes, atan2 heading), except that the values stay on
// the autograd graph of the head output: the selection (top-K, score
// threshold, centre range, NMS) is made on detached values and is not
// differentiated; the kept boxes are gathered from the live maps. So for
// the same head output the boxes equal decode_detections' (to float
// rounding) and carry gradients.
//
// boxes_in_common_frame maps a view's boxes through its 4x4 similarity
// (advmix_sampler.h: the view's pose, augmented frame -> scan frame):
// centres by the affine map, sizes by its scale; differentiable.
#pragma once

#include <ATen/core/Tensor.h>

#include <Eigen/Core>
#include <vector>

#include "model/center_targets.h"
#include "model/detector_config.h"
#include "model/head_output.h"

namespace toda::stages {

struct StudentBoxes {
  std::vector<at::Tensor> boxes;   // per frame: float32 [K, 7] (x, y, z, dx, dy, dz, heading), differentiable
  std::vector<at::Tensor> scores;  // per frame: float32 [K], detached
};

// Throws std::invalid_argument for mismatched maps or a bad config.
StudentBoxes differentiable_detections(const toda::model::HeadOutput& output, const std::vector<int>& classes_per_task,
                                       const toda::model::HeadGrid& grid,
                                       const toda::model::PostProcessConfig& config);

// [K, >= 6] boxes -> [K, 6] (x, y, z, dx, dy, dz) under `similarity`
// (a 4x4 x -> A x + t with A = s * orthogonal). Throws std::invalid_argument
// when the matrix is not a similarity (non-finite, or a non-uniform scale).
at::Tensor boxes_in_common_frame(const at::Tensor& boxes, const Eigen::Matrix4d& similarity);

}  // namespace toda::stages
