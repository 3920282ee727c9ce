// CenterPoint training targets: for every detection task, a Gaussian heatmap
// per class on the head-output grid and, per object, the index of its centre
// cell, a validity mask and the regression targets the CenterHead predicts.
//
// Guarantees (as OpenPCDet's CenterHead.assign_targets, with the differences
// noted):
//  - The Gaussian radius is CornerNet's, as centernet_utils.gaussian_radius
//    computes it, in float32 from the box's dx and dy in head cells,
//    truncated to an integer and raised to min_radius.
//  - The Gaussian has sigma = (2 * radius + 1) / 6, values below
//    DBL_EPSILON of its peak are zero, and overlapping Gaussians are merged by
//    an element-wise max. The centre cell of every drawn box holds exactly 1.
//  - Objects fill the slots 0.. in gt order; at most max_objects per frame
//    and task. Boxes of classes outside the task, padding rows (class 0), boxes
//    with a non-positive dx, dy or dz, and boxes whose centre lies outside the grid
//    are skipped (OpenPCDet clamps such centres onto the border instead; its
//    data pipeline has removed them by then). A skipped box takes no slot.
//  - Unused slots have mask 0, index 0 and all-zero regression targets.
//  - Non-finite values in a real (class > 0) box, a class that is not an
//    integer in [0, number of classes], or a malformed tensor throw
//    std::invalid_argument naming the frame and the box.
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <cstdint>
#include <vector>

#include "model/detector_config.h"
#include "model/point_filter.h"

namespace toda::model {

// The head-output grid (see head_output.h): cell (h, w) spans
// x in [x_min + w * cell_x, x_min + (w + 1) * cell_x) and likewise y with h,
// so its centre is at x_min + (w + 0.5) * cell_x.
struct HeadGrid {
  double x_min = 0;
  double y_min = 0;
  double cell_x = 0;   // metres: pillar size in x times out_size_factor
  double cell_y = 0;
  std::int64_t width = 0;   // W: cells along x
  std::int64_t height = 0;  // H: cells along y
};

// The grid of a detector with this range, pillar size and out_size_factor:
// the pillar grid (extent / pillar size, rounded) integer-divided by the
// factor, as OpenPCDet's grid_size // feature_map_stride. Throws
// std::invalid_argument for a non-positive size, factor or extent.
HeadGrid make_head_grid(const PointCloudRange& range, const std::array<float, 2>& pillar_size,
                        int out_size_factor);

// CornerNet's radius for a box of `height` x `width` cells at min_overlap:
// the smallest of the three cases' roots, each taken as
// (b + sqrt(b^2 - 4ac)) / 2 exactly as centernet_utils.gaussian_radius does
// (not divided by 2a); float32 throughout.
float gaussian_radius(float height, float width, float min_overlap);

// Max-merges a Gaussian of the given integer radius centred on cell
// (cx, cy) into `heatmap`, a float32 CPU [H, W] tensor, cropping it at the
// borders. Throws std::invalid_argument for a negative radius or a wrong
// tensor.
void draw_gaussian(const at::Tensor& heatmap, std::int64_t cx, std::int64_t cy, int radius);

struct TaskTargets {
  at::Tensor heatmap;      // float32 [B, C_task, H, W], values in [0, 1]
  at::Tensor indices;      // int64 [B, max_objects]: h * W + w of each object's centre cell
  at::Tensor mask;         // bool [B, max_objects]: slot holds an object
  // float32 [B, max_objects, 8 or 10]: the centre's sub-cell offset from
  // the cell's lower corner (x, y; in cells, in [0, 1)), centre z (m),
  // log dx, log dy, log dz (m), cos and sin of the heading[, vx, vy (m/s)].
  at::Tensor box_targets;
};

// gt_boxes: float [B, M, 8] (x, y, z, dx, dy, dz, heading, class) or
// [B, M, 10] (..., heading, vx, vy, class), as DetectionBatch::gt_boxes, on
// any device; class c + 1 is the detector's c-th class, tasks taking the
// classes in order (classes_per_task[t] of them for task t). The targets are
// built on the CPU and returned on gt_boxes' device. with_velocity needs the
// 10-column layout.
std::vector<TaskTargets> build_center_targets(const at::Tensor& gt_boxes,
                                              const std::vector<int>& classes_per_task,
                                              const HeadGrid& grid, const TargetConfig& config,
                                              bool with_velocity);

}  // namespace toda::model
