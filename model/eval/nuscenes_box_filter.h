// The devkit's filter_eval_boxes: which ground-truth and predicted boxes
// take part in the nuScenes detection evaluation.
//
// Rules, in the devkit's order, applied to every sample:
//  1. range: keep a box only if its class is evaluated and its BEV distance
//     from the ego vehicle, |ego_translation.xy|, is below the class range
//     (strictly: 50 m for car);
//  2. points: drop boxes with num_pts == 0 (ground truth with no LiDAR or
//     radar point; -1, the default of predictions, is kept);
//  3. bike racks: drop bicycle and motorcycle boxes whose centre lies inside
//     one of the sample's static_object.bicycle_rack boxes (inclusive
//     faces). Applied only when the racks are given, i.e. when the ground
//     truth comes from a nuScenes database; the DetectionBox JSON cannot
//     carry them.
// Order within each sample is kept. A box without ego_translation throws
// toda::data::DatasetError naming it (the distance rule needs it).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <unordered_map>
#include <vector>

#include "model/eval/nuscenes_detection_config.h"
#include "model/eval/nuscenes_eval_boxes.h"

namespace toda::eval::nuscenes {

// An annotation's box in the global frame (the devkit's utils Box).
struct OrientedBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  // width, length, height
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
};

// True when p lies inside the box or on its faces (the devkit's points_in_box).
bool contains_point(const OrientedBox& box, const Eigen::Vector3d& p);

// The bicycle racks of each sample, by sample token.
using BikeRacks = std::unordered_map<std::string, std::vector<OrientedBox>>;

// Filters `boxes` in place; `racks` may be null (rule 3 skipped).
void filter_eval_boxes(EvalBoxes& boxes, const DetectionConfig& config, const BikeRacks* racks = nullptr);

}  // namespace toda::eval::nuscenes
