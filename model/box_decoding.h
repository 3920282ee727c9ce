// Turns the CenterHead's output maps into metric boxes: per task, the top-K
// heatmap peaks, their regressed boxes, a score and range filter, and rotated
// BEV NMS (OpenPCDet's CenterHead.generate_predicted_boxes with
// class-agnostic NMS inside each task).
//
// Guarantees:
//  - Per frame and task: score = sigmoid(heatmap); the K = min(max_pre_nms,
//    C * H * W) best (class, cell) pairs; for cell (h, w) the box centre is
//    x = x_min + (w + center[0]) * cell_x, y = y_min + (h + center[1]) * cell_y
//    (head_output.h's cells, center_targets.h's offsets), z = center_z,
//    sizes exp(dim), heading atan2(sin, cos) in (-pi, pi], velocity as
//    predicted.
//  - A candidate survives when score > score_threshold, its centre lies in
//    post_center_range (bounds inclusive) and every value is finite; then
//    rotated BEV NMS at nms_iou_threshold keeps at most max_post_nms boxes
//    of the task, in descending score order.
//  - The tasks' detections are concatenated in task order. Computed in
//    float32 on the maps' device, without gradients.
//  - Mismatched maps, task counts or an invalid post-processing config throw
//    std::invalid_argument.
#pragma once

#include <ATen/core/Tensor.h>

#include <vector>

#include "model/center_targets.h"
#include "model/detector_config.h"
#include "model/head_output.h"

namespace toda::model {

struct FrameDetections {
  at::Tensor boxes;   // float32 [K, 7] (x, y, z, dx, dy, dz, heading) or [K, 9] (..., vx, vy)
  at::Tensor scores;  // float32 [K]
  at::Tensor labels;  // int64 [K]: 1-based class index into the detector's class names, as gt_boxes
};

// One FrameDetections per frame of the batch. classes_per_task gives the
// class count of each task (tasks take the classes in order).
std::vector<FrameDetections> decode_detections(const HeadOutput& output, const std::vector<int>& classes_per_task,
                                               const HeadGrid& grid, const PostProcessConfig& config);

}  // namespace toda::model
