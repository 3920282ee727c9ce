// Ground truth for the nuScenes detection evaluation straight from a
// nuScenes database (<dataroot>/<version>), built exactly as the devkit's
// load_gt / add_center_dist / filter_eval_boxes inputs are.
//
// For each requested sample, in the given order, every sample_annotation
// whose category has a detection name (nuscenes_categories.h) becomes an
// EvalBox, in table order:
//   translation, size, rotation   the annotation's (global frame)
//   velocity                      the devkit's box_velocity: (next - prev) /
//                                 (t_next - t_prev) over the neighbouring
//                                 annotations of the instance (itself at a
//                                 track end), NaN for a lone annotation or
//                                 when the gap exceeds 1.5 s (3 s centred)
//   num_pts                       num_lidar_pts + num_radar_pts
//   attribute_name                its single attribute, "" when it has none
//   detection_score               -1
//   ego_translation               translation - the ego position of the
//                                 sample's LIDAR_TOP key frame
// An annotation with more than one attribute, a sample token that is not in
// the database, or a sample without LIDAR_TOP throws toda::data::DatasetError.
#pragma once

#include <string>
#include <vector>

#include "augment/data/nuscenes_database.h"
#include "model/eval/nuscenes_box_filter.h"
#include "model/eval/nuscenes_eval_boxes.h"

namespace toda::eval::nuscenes {

// The devkit's load_gt over these samples, with ego_translation set.
EvalBoxes load_ground_truth(const data::nuscenes::Database& db, const std::vector<std::string>& sample_tokens);

// The devkit's add_center_dist: ego_translation of every box from its
// sample's LIDAR_TOP ego pose (overwriting any value). Throws for a sample
// token the database lacks.
void add_center_dist(const data::nuscenes::Database& db, EvalBoxes& boxes);

// The static_object.bicycle_rack annotations of these samples.
BikeRacks load_bike_racks(const data::nuscenes::Database& db, const std::vector<std::string>& sample_tokens);

}  // namespace toda::eval::nuscenes
