// CenterPoint: the pillar CenterPoint detector, composed as OpenPCDet does:
//   vfe (PillarEncoder) -> map_to_bev (scatter_to_bev) -> backbone_2d
//   (BevBackbone) -> dense_head (CenterHead).
//
// forward(batch) maps a DetectionBatch to the head's maps (head_output.h).
// Parameter and buffer names are stable and OpenPCDet-like
// ("vfe.pfn_layers.0.linear.weight", "backbone_2d.blocks.0.1.weight",
// "dense_head.heads_list.0.hm.1.bias"), so checkpoints and their Python
// readers can rely on them. The same code runs on CPU and CUDA and in any
// floating dtype (model->to(at::kDouble) for finite differences); if the
// batch's points require grad, the outputs are differentiable in them.
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <array>
#include <vector>

#include "model/bev_backbone.h"
#include "model/center_head.h"
#include "model/center_targets.h"
#include "model/detection_batch.h"
#include "model/detector_config.h"
#include "model/head_output.h"
#include "model/pillar_encoder.h"

namespace toda::model {

// Every intermediate of one forward pass, for tests and analysis.
struct CenterPointTrace {
  PillarFeatures pillars;  // per-pillar features and the point -> pillar map
  at::Tensor bev;          // [B, C, ny, nx] scattered canvas
  at::Tensor features;     // [B, C', H, W] backbone output
  HeadOutput head;
};

class CenterPointImpl : public torch::nn::Module {
 public:
  // Validates `config` (std::invalid_argument naming the key).
  explicit CenterPointImpl(DetectorConfig config);

  // batch.points [N, 5] on the model's device; throws std::invalid_argument
  // for a bad shape, batch size, or frame index outside the batch.
  HeadOutput forward(const DetectionBatch& batch);
  CenterPointTrace forward_trace(const DetectionBatch& batch);

  const DetectorConfig& config() const { return config_; }
  std::array<int, 2> grid_size() const { return grid_; }          // {nx, ny} pillars
  std::array<int, 2> out_grid_size() const { return out_grid_; }  // {W, H} head cells
  // The head-output grid in metres, for targets and decoding.
  HeadGrid head_grid() const;
  // Classes of each task, in task order (targets and decoding take them).
  std::vector<int> classes_per_task() const;
  // The device of the parameters.
  c10::Device device() const;

  PillarEncoder vfe{nullptr};
  BevBackbone backbone_2d{nullptr};
  CenterHead dense_head{nullptr};

 private:
  DetectorConfig config_;
  std::array<int, 2> grid_{};
  std::array<int, 2> out_grid_{};
};
TORCH_MODULE(CenterPoint);

}  // namespace toda::model
