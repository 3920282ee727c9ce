#include "model/eval/nuscenes_box_filter.h"

#include <algorithm>
#include <cmath>

#include "augment/data/dataset.h"

namespace toda::eval::nuscenes {

bool contains_point(const OrientedBox& box, const Eigen::Vector3d& p) {
  const Eigen::Vector3d local = box.rotation.normalized().toRotationMatrix().transpose() * (p - box.center);
  // The box's x axis runs along its length, y along its width.
  return std::abs(local.x()) <= box.size.y() / 2 && std::abs(local.y()) <= box.size.x() / 2 &&
         std::abs(local.z()) <= box.size.z() / 2;
}

void filter_eval_boxes(EvalBoxes& boxes, const DetectionConfig& config, const BikeRacks* racks) {
  static const std::vector<OrientedBox> kNoRacks;
  for (std::size_t s = 0; s < boxes.num_samples(); ++s) {
    const std::string& token = boxes.sample_tokens()[s];
    std::vector<EvalBox>& list = boxes.boxes(s);
    for (std::size_t i = 0; i < list.size(); ++i)
      if (!list[i].ego_translation)
        throw data::DatasetError(box_location(boxes.source, token, i) +
                                 ": key 'ego_translation': missing (needed for the class range)");
    const std::vector<OrientedBox>* sample_racks = &kNoRacks;
    if (racks) {
      const auto it = racks->find(token);
      if (it != racks->end()) sample_racks = &it->second;
    }
    const auto drop = [&](const EvalBox& b) {
      const double range = config.range_of(b.detection_name);
      if (!(b.ego_dist() < range)) return true;
      if (b.num_pts == 0) return true;
      if (b.detection_name == "bicycle" || b.detection_name == "motorcycle")
        for (const OrientedBox& rack : *sample_racks)
          if (contains_point(rack, b.translation)) return true;
      return false;
    };
    list.erase(std::remove_if(list.begin(), list.end(), drop), list.end());
  }
}

}  // namespace toda::eval::nuscenes
