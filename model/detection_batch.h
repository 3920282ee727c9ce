// DetectionBatch: the detector's input, a batch of LiDAR frames as tensors.
//
// Points of every frame are concatenated with their frame's index in the
// first column, so frames of any size share one tensor with no padding and
// no per-frame point cap. Boxes are padded to the largest box count.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

#include "augment/data/frame.h"

namespace toda::model {

struct DetectionBatch {
  // float32 [N, 5]: frame index in the batch, x, y, z, intensity.
  at::Tensor points;
  // float32 [B, M, 8]: x, y, z, dx, dy, dz, heading, class. class is the
  // 1-based index into the detector's class names; 0 marks padding.
  at::Tensor gt_boxes;
  std::int64_t batch_size = 0;
  std::vector<std::string> frame_ids;  // one per frame, for results files
};

// Collates `frames` (points already normalised and cropped by the augment
// pipeline). Boxes whose class is not in `class_names` (to_string of
// ObjectClass: "car", "truck", ...) are left out. Non-finite points are
// dropped. Throws std::invalid_argument for an empty batch.
DetectionBatch make_detection_batch(const std::vector<toda::data::Frame>& frames,
                                    const std::vector<std::string>& class_names);

// The same batch on `device` (points and boxes copied).
DetectionBatch to_device(const DetectionBatch& batch, const c10::Device& device);

}  // namespace toda::model
