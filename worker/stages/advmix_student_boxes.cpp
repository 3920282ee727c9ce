#include "worker/stages/advmix_student_boxes.h"

#include <ATen/TensorOperators.h>
#include <ATen/ops/atan2.h>
#include <ATen/ops/cat.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/exp.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/isfinite.h>
#include <ATen/ops/matmul.h>
#include <ATen/ops/sigmoid.h>
#include <ATen/ops/tensor.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "model/detection_loss.h"
#include "model/rotated_nms.h"

namespace toda::stages {

StudentBoxes differentiable_detections(const toda::model::HeadOutput& output, const std::vector<int>& classes_per_task,
                                       const toda::model::HeadGrid& grid,
                                       const toda::model::PostProcessConfig& config) {
  if (output.empty() || output.size() != classes_per_task.size()) {
    throw std::invalid_argument("student boxes: " + std::to_string(output.size()) + " task outputs for " +
                                std::to_string(classes_per_task.size()) + " tasks");
  }
  if (config.max_pre_nms < 1 || config.max_post_nms < 1 || !(config.nms_iou_threshold >= 0) ||
      !(config.nms_iou_threshold <= 1) || !std::isfinite(config.score_threshold)) {
    throw std::invalid_argument("student boxes: invalid post-processing (max_pre_nms, max_post_nms, nms_iou_threshold, "
                                "score_threshold)");
  }
  const std::int64_t batch = output[0].heatmap.size(0);
  std::vector<std::vector<at::Tensor>> boxes(static_cast<std::size_t>(batch)), scores(static_cast<std::size_t>(batch));
  for (std::size_t t = 0; t < output.size(); ++t) {
    const toda::model::TaskOutput& task = output[t];
    const at::Tensor& hm = task.heatmap;
    if (!hm.defined() || hm.dim() != 4 || hm.size(0) != batch || hm.size(1) != classes_per_task[t] ||
        hm.size(2) != grid.height || hm.size(3) != grid.width) {
      throw std::invalid_argument("student boxes: task " + std::to_string(t) + " heatmap does not match the grid");
    }
    const std::int64_t classes = hm.size(1), width = hm.size(3), cells = hm.size(2) * width;
    const std::int64_t k = std::min<std::int64_t>(config.max_pre_nms, classes * cells);
    const at::Tensor probabilities = at::sigmoid(hm.detach().to(at::kFloat)).reshape({batch, classes * cells});
    auto [top_scores, flat_index] = probabilities.topk(k, 1);
    const at::Tensor cell = flat_index.remainder(cells);
    const at::Tensor row = cell.div(width, "floor").to(at::kFloat);
    const at::Tensor column = cell.remainder(width).to(at::kFloat);
    const at::Tensor maps = toda::model::regression_maps(task).to(at::kFloat);  // live
    const std::int64_t channels = maps.size(1);
    const at::Tensor reg =
        maps.reshape({batch, channels, cells}).gather(2, cell.unsqueeze(1).expand({batch, channels, k})).permute({0, 2, 1});
    const at::Tensor decoded = at::cat({(column + reg.select(2, 0)).mul(grid.cell_x).add(grid.x_min).unsqueeze(2),
                                        (row + reg.select(2, 1)).mul(grid.cell_y).add(grid.y_min).unsqueeze(2),
                                        reg.slice(2, 2, 3), at::exp(reg.slice(2, 3, 6)),
                                        at::atan2(reg.slice(2, 7, 8), reg.slice(2, 6, 7))},
                                       2);
    const at::Tensor fixed = decoded.detach();
    const auto& r = config.post_center_range;
    const at::Tensor lo = at::tensor({r[0], r[1], r[2]}, fixed.options());
    const at::Tensor hi = at::tensor({r[3], r[4], r[5]}, fixed.options());
    const at::Tensor centres = fixed.slice(2, 0, 3);
    const at::Tensor valid = top_scores.gt(config.score_threshold)
                                 .logical_and(centres.ge(lo).all(2))
                                 .logical_and(centres.le(hi).all(2))
                                 .logical_and(at::isfinite(fixed).all(2));
    for (std::int64_t b = 0; b < batch; ++b) {
      const at::Tensor selected = valid[b].nonzero().squeeze(1);
      const at::Tensor frame_scores = top_scores[b].index_select(0, selected);
      const at::Tensor keep = toda::model::rotated_nms(fixed[b].index_select(0, selected), frame_scores,
                                                       config.nms_iou_threshold, config.max_post_nms);
      const at::Tensor chosen = selected.index_select(0, keep);
      boxes[static_cast<std::size_t>(b)].push_back(decoded[b].index_select(0, chosen));
      scores[static_cast<std::size_t>(b)].push_back(frame_scores.index_select(0, keep));
    }
  }
  StudentBoxes out;
  for (std::size_t b = 0; b < boxes.size(); ++b) {
    out.boxes.push_back(at::cat(boxes[b], 0));
    out.scores.push_back(at::cat(scores[b], 0));
  }
  return out;
}

at::Tensor boxes_in_common_frame(const at::Tensor& boxes, const Eigen::Matrix4d& similarity) {
  if (!boxes.defined() || boxes.dim() != 2 || boxes.size(1) < 6) {
    throw std::invalid_argument("boxes_in_common_frame: boxes must be [K, >= 6]");
  }
  if (!similarity.allFinite()) throw std::invalid_argument("boxes_in_common_frame: the transform is not finite");
  const Eigen::Matrix3d a = similarity.topLeftCorner<3, 3>();
  const double scale = std::cbrt(std::abs(a.determinant()));
  if (!(scale > 0) || !(a.transpose() * a).isApprox(scale * scale * Eigen::Matrix3d::Identity(), 1e-6)) {
    throw std::invalid_argument("boxes_in_common_frame: the transform is not a similarity (uniform scale)");
  }
  Eigen::Matrix<float, 3, 3, Eigen::RowMajor> a_t = a.transpose().cast<float>();
  Eigen::Vector3f t = similarity.topRightCorner<3, 1>().cast<float>();
  const auto options = boxes.options().dtype(at::kFloat);
  const at::Tensor a_tensor = at::from_blob(a_t.data(), {3, 3}, at::kFloat).clone().to(options.device());
  const at::Tensor t_tensor = at::from_blob(t.data(), {3}, at::kFloat).clone().to(options.device());
  const at::Tensor b = boxes.to(at::kFloat);
  const at::Tensor centres = at::matmul(b.slice(1, 0, 3), a_tensor) + t_tensor;
  const at::Tensor sizes = b.slice(1, 3, 6) * scale;
  return at::cat({centres, sizes}, 1);
}

}  // namespace toda::stages
