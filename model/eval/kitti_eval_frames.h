// The frames of a KITTI evaluation from two folders of label-format text
// files: ground truth (label_2) and detections (result files, score as the
// 16th value), matched by file name (<frame>.txt).
//
// Guarantees: frames come sorted by name. Every ground-truth file needs a
// detection file (an empty file means no detections) and every detection
// file a ground-truth file; otherwise, and for a folder that is missing,
// has no .txt file, or a file that does not parse (kitti_label.h: errors
// name the file and line) or a detection without a score, read_eval_frames
// throws toda::data::DatasetError naming the file.
#pragma once

#include <string>
#include <vector>

#include "model/eval/kitti_average_precision.h"

namespace toda::eval::kitti {

std::vector<EvalFrame> read_eval_frames(const std::string& ground_truth_dir, const std::string& detection_dir);

}  // namespace toda::eval::kitti
