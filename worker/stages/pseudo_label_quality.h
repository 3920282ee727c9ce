// How good a pseudo-label artifact's boxes are, measured against the
// unlabelled scans' own boxes where the dataset has them (every benchmark
// draws its unlabelled scans from a labelled split and hides the labels).
// A report for the reader of a run: the hidden boxes never reach a sample
// source, a loss or a pseudo-label (ExperimentData keeps them apart).
//
// The boxes scored are those the artifact holds (the teacher's after the
// pseudo_labels filter: score >= keep_threshold), against the hidden
// boxes as `toda run`'s evaluation scores a model (the nuScenes-style
// metric of detector_evaluation.h, ground truth with 0 points dropped):
// the mean distance AP of the kept boxes, and at 2 m the recall they reach
// and their precision there.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "augment/data/box.h"

namespace toda::stages {

struct PseudoLabelQuality {
  std::size_t frames = 0;
  std::size_t kept_boxes = 0;   // pseudo-boxes of the detector's classes
  std::size_t truth_boxes = 0;  // hidden boxes of those classes that count (in range, > 0 points)
  double mean_ap = 0;           // nuScenes mAP of the kept boxes over the detector's classes
  double recall = 0;            // at 2 m, mean over the classes
  double precision = 0;         // at that recall, mean over the classes

  // {"frames", "kept_boxes", "truth_boxes", "mean_ap", "recall_2m",
  //  "precision_2m"}.
  nlohmann::ordered_json to_json() const;
};

// Scores the artifact's record of frame_ids[i] against truth[i] for
// `class_names`. Throws std::invalid_argument when the lists differ in
// length or are empty, and toda::data::DatasetError when the artifact
// cannot be read or lacks one of the frames.
PseudoLabelQuality measure_pseudo_label_quality(const std::string& artifact_path,
                                                const std::vector<std::string>& frame_ids,
                                                const std::vector<std::vector<toda::data::Box3D>>& truth,
                                                const std::vector<std::string>& class_names);

}  // namespace toda::stages
