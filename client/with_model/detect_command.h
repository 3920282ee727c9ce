// `toda detect`: runs a trained detector over a dataset split and writes its
// boxes in a results format that `toda eval` (and the official tools) score.
//
//   toda detect --config MODEL.yaml|TRAIN.yaml --checkpoint C.pt
//               --data FORMAT:ROOT[:SPLIT] --format nuscenes|kitti --out P
//               [--device cuda] [--batch-size N] [--limit N]
//
//  - nuscenes: P is the devkit's results JSON (DetectionBox fields grouped
//    by sample token, meta use_lidar) with every box in the global frame
//    through the frame's pose; ego_translation is set: from the ego poses
//    of the database (as the devkit's add_center_dist) when the data is a
//    nuScenes dataroot, otherwise the box centre minus the sensor position.
//  - kitti: P is a folder of <frame_id>.txt result files (label_2 lines
//    with the score), in each frame's calibration for KITTI data, KITTI's
//    default calibration otherwise.
// The frames get the detector's preprocessing (frame_dataset.h). Errors
// are logged with their file and place and exit with 1.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

void add_detect_command(CLI::App& app, int& exit_code);

}  // namespace toda::client
