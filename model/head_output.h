// HeadOutput: what the CenterHead predicts on the BEV grid, one TaskOutput
// per detection task (a task is a group of classes sharing one heatmap
// branch). Targets, losses and decoding all read this layout.
//
// Every map is float [B, C, H, W] on the BEV output grid (the input pillar
// grid divided by the head's out_size_factor). Cell (h, w) covers
// x = x_min + (w + 0.5) * pillar_x * out_size_factor, and likewise y with h.
#pragma once

#include <ATen/core/Tensor.h>

#include <vector>

namespace toda::model {

struct TaskOutput {
  at::Tensor heatmap;   // [B, num_classes_of_task, H, W] logits (sigmoid gives the score)
  at::Tensor center;    // [B, 2, H, W] sub-cell offset of the box centre, in cells
  at::Tensor center_z;  // [B, 1, H, W] box centre z, metres
  at::Tensor dim;       // [B, 3, H, W] log(dx), log(dy), log(dz)
  at::Tensor rot;       // [B, 2, H, W] cos(heading), sin(heading)
  at::Tensor vel;       // [B, 2, H, W] vx, vy in m/s; undefined when the head has no velocity
};

using HeadOutput = std::vector<TaskOutput>;

}  // namespace toda::model
