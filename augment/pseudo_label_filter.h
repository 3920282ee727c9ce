// Pseudo-label filtering: what the teacher's raw detections go through before
// they become a scan's pseudo-boxes (TODA stage 2, as the reference does it).
//
//   1. score > detection_threshold (0.1), the detector's test threshold;
//   2. greedy rotated-BEV NMS in descending score order: a box whose BEV IoU
//      with a kept box exceeds nms_iou (0.2) is dropped;
//   3. at most max_boxes (83) of the survivors, highest scores first;
//   4. the stage-2 loader keeps those with score >= keep_threshold (0.3).
//
// Ties in score keep the input order (stable), so the result is a pure
// function of the input list. Boxes keep every field (class, id, ...);
// a non-finite score or box parameter throws std::invalid_argument naming
// the box index.
#pragma once

#include <vector>

#include "augment/data/box.h"

namespace toda::augment {

struct PseudoLabelOptions {
  double detection_threshold = 0.1;
  double nms_iou = 0.2;
  int max_boxes = 83;
  double keep_threshold = 0.3;
};

std::vector<toda::data::Box3D> filter_pseudo_labels(const std::vector<toda::data::Box3D>& detections,
                                                    const PseudoLabelOptions& options = {});

}  // namespace toda::augment
