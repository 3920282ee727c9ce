// The small CenterPoint-pillar detectors the model and stage tests train in
// seconds: 64 x 64 pillars of 0.4 m over +-12.8 m, two backbone blocks of
// stride 2 and head cells of 0.8 m. Only the channel widths differ between
// tests; every other field keeps the DetectorConfig default.
#pragma once

#include <string>

#include "model/detector_config.h"

namespace toda::model::testing {

struct SmallDetectorWidths {
  int encoder = 8;             // both PFN layers
  int backbone_block1 = 8;
  int backbone_block2 = 16;
  int upsample = 8;            // both upsampling branches
  int head = 8;                // the shared conv and every task branch
};

inline DetectorConfig small_detector_config(const std::string& name, const SmallDetectorWidths& w) {
  DetectorConfig c;
  c.name = name;
  c.point_cloud_range = {-12.8f, -12.8f, -2.f, 12.8f, 12.8f, 4.f};
  c.encoder.pillar_size = {0.4f, 0.4f};
  c.encoder.filters = {w.encoder, w.encoder};
  c.backbone.layer_nums = {1, 1};
  c.backbone.layer_strides = {2, 2};
  c.backbone.num_filters = {w.backbone_block1, w.backbone_block2};
  c.backbone.upsample_strides = {1, 2};
  c.backbone.num_upsample_filters = {w.upsample, w.upsample};
  c.head.shared_conv_channels = w.head;
  c.head.head_conv_channels = w.head;
  c.targets.out_size_factor = 2;
  return c;
}

// The training tests' variant: heading weighted 0.2 in the regression loss
// and a learning rate that moves a tiny model within a few steps.
inline DetectorConfig small_training_config(const std::string& name, const SmallDetectorWidths& w) {
  DetectorConfig c = small_detector_config(name, w);
  c.loss.code_weights = {1, 1, 1, 1, 1, 1, 0.2, 0.2};
  c.optimizer.lr = 3e-3;
  return c;
}

}  // namespace toda::model::testing
