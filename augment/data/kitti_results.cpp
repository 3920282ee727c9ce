#include "augment/data/kitti_results.h"

#include <cmath>

#include "augment/data/dataset.h"
#include "augment/data/frame.h"
#include "augment/data/file_io.h"
#include "augment/data/kitti_label.h"
#include "augment/data/kitti_split.h"
#include "augment/data/kitti_text.h"

namespace toda::data {

std::string format_kitti_results(const std::vector<Box3D>& boxes, const KittiCalib& calib,
                                 const std::string& name, const KittiImageSize& image) {
  const double shift = ground_shift_z(DatasetKind::kKitti);
  std::vector<KittiObject> objects;
  objects.reserve(boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const std::string where = name + ": box " + std::to_string(i);
    Box3D lidar = boxes[i];
    check_box_for_kitti(lidar, where);
    if (!std::isfinite(lidar.score)) throw DatasetError(where + ": non-finite score");
    lidar.center.z() -= shift;
    KittiObject o = box_to_kitti_object(lidar, calib, image);
    o.truncated = -1;
    o.occluded = -1;
    o.score = lidar.score;
    check_object_for_kitti(o, where);
    objects.push_back(std::move(o));
  }
  return format_kitti_labels(objects);
}

void write_kitti_results(const std::string& dir, const std::string& frame_id, const std::vector<Box3D>& boxes,
                         const KittiCalib& calib, const KittiImageSize& image) {
  if (!is_valid_kitti_frame_id(frame_id))
    throw DatasetError(dir + ": frame id " + kitti::quote_token(frame_id) + " is not a KITTI frame id ([A-Za-z0-9_-]+)");
  const std::string path = dir + "/" + frame_id + ".txt";
  const std::string text = format_kitti_results(boxes, calib, path, image);
  make_directories(dir);
  write_file_atomically(path, text);
}

}  // namespace toda::data
