#include "model/centerpoint.h"

#include <stdexcept>
#include <string>
#include <utility>

#include "model/bev_scatter.h"

namespace toda::model {

CenterPointImpl::CenterPointImpl(DetectorConfig config) : config_(std::move(config)) {
  validate_detector_config(config_, "CenterPoint config '" + config_.name + "'");
  grid_ = config_.grid_size();
  out_grid_ = config_.out_grid_size();
  vfe = register_module("vfe", PillarEncoder(config_.encoder, config_.point_cloud_range));
  backbone_2d = register_module("backbone_2d", BevBackbone(config_.backbone, vfe->output_channels()));
  dense_head = register_module("dense_head", CenterHead(config_.head, backbone_2d->output_channels()));
}

CenterPointTrace CenterPointImpl::forward_trace(const DetectionBatch& batch) {
  if (batch.batch_size < 1)
    throw std::invalid_argument("CenterPoint: batch_size must be >= 1, got " + std::to_string(batch.batch_size));
  CenterPointTrace t;
  t.pillars = vfe->forward(batch.points);
  t.bev = scatter_to_bev(t.pillars.features, t.pillars.pillars.coords, batch.batch_size, grid_);
  t.features = backbone_2d->forward(t.bev);
  t.head = dense_head->forward(t.features);
  return t;
}

HeadGrid CenterPointImpl::head_grid() const {
  return make_head_grid(config_.point_cloud_range, config_.encoder.pillar_size, config_.targets.out_size_factor);
}

std::vector<int> CenterPointImpl::classes_per_task() const {
  std::vector<int> counts;
  for (const auto& task : config_.head.tasks) counts.push_back(static_cast<int>(task.size()));
  return counts;
}

c10::Device CenterPointImpl::device() const { return parameters().front().device(); }

HeadOutput CenterPointImpl::forward(const DetectionBatch& batch) { return forward_trace(batch).head; }

}  // namespace toda::model
