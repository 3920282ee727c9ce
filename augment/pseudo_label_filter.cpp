#include "augment/pseudo_label_filter.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

#include "augment/data/geometry.h"

namespace toda::augment {

using toda::data::Box3D;

std::vector<Box3D> filter_pseudo_labels(const std::vector<Box3D>& detections, const PseudoLabelOptions& options) {
  if (options.max_boxes < 0) throw std::invalid_argument("pseudo labels: max_boxes must be >= 0");
  if (!(options.nms_iou >= 0.0 && options.nms_iou <= 1.0)) throw std::invalid_argument("pseudo labels: nms_iou must be in [0, 1]");
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    const Box3D& b = detections[i];
    if (!std::isfinite(b.score) || !b.center.allFinite() || !b.size.allFinite() || !std::isfinite(b.heading)) {
      throw std::invalid_argument("pseudo labels: detection " + std::to_string(i) + " has a non-finite value");
    }
    if (b.score > options.detection_threshold) order.push_back(i);
  }
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return detections[a].score > detections[b].score; });

  std::vector<Box3D> kept;
  for (std::size_t i : order) {
    if (static_cast<int>(kept.size()) >= options.max_boxes) break;
    const Box3D& candidate = detections[i];
    const bool suppressed = std::any_of(kept.begin(), kept.end(), [&](const Box3D& k) {
      return toda::data::bev_iou(k, candidate) > options.nms_iou;
    });
    if (!suppressed) kept.push_back(candidate);
  }
  kept.erase(std::remove_if(kept.begin(), kept.end(),
                            [&](const Box3D& b) { return !(b.score >= options.keep_threshold); }),
             kept.end());
  return kept;
}

}  // namespace toda::augment
