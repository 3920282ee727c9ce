// Sample: what the augmentation pipeline (augment_pipeline.h) carries from op
// to op. A Frame, plus what some ops need beside it:
//   - labels: whether the boxes are ground truth or a teacher's pseudo-boxes
//     (with scores). Adversarial Point Augmentation perturbs only
//     pseudo-labelled frames; labelled frames are never perturbed.
//   - gradient: the teacher's d(loss)/d(xyz), one row per point, as the
//     scan was loaded. Adversarial Point Augmentation consumes it; any op
//     that changes the points drops it (its rows would no longer match).
//   - point_origin / box_origin: where each point and box came from (the
//     source scan, the target scan, a paste, an adversarial copy), kept
//     exact through every op, for pictures and tests.
//
// SampleInputs names the frames one pipeline run reads: `primary` (the
// sample being built) and an optional `partner` (the second frame of
// TargetMix, Point-CutMix and Point-MixUp).
//
// Guarantees: check_sample() accepts exactly the samples whose side channels
// match the frame (gradient rows, origin lengths, ring/time lengths) and
// whose points, gradient and boxes are finite; anything else throws
// toda::data::DatasetError naming the sample and the first bad row.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "augment/adversarial_points.h"
#include "augment/data/frame.h"

namespace toda::augment {

enum class Origin : std::uint8_t {
  kSource = 0,  // the source-domain scan (after LiDAR distribution matching)
  kTarget = 1,  // the target-domain scan
  kPasted = 2,  // pasted instances: GT sampling, TargetMix's instance paste
  kAdded = 3,   // copies added by Adversarial Point Augmentation
};
const char* to_string(Origin origin);

enum class InputSlot { kPrimary = 0, kPartner = 1 };
const char* to_string(InputSlot slot);  // "primary", "partner"
// Inverse of to_string; throws std::invalid_argument.
InputSlot parse_input_slot(const std::string& name);

struct Sample {
  toda::data::Frame frame;
  FrameLabels labels = FrameLabels::kGroundTruth;
  std::optional<PointGradient> gradient;  // rows == frame.points.size()
  std::vector<Origin> point_origin;       // one per point
  std::vector<Origin> box_origin;         // one per box
};

// A sample whose every point and box has `origin`.
Sample make_sample(toda::data::Frame frame, Origin origin, FrameLabels labels = FrameLabels::kGroundTruth,
                   std::optional<PointGradient> gradient = std::nullopt);

struct SampleInputs {
  Sample primary;
  std::optional<Sample> partner;

  // The named input; throws std::invalid_argument when the partner is asked
  // for and absent.
  Sample& at(InputSlot slot);
  const Sample& at(InputSlot slot) const;
  bool has(InputSlot slot) const { return slot == InputSlot::kPrimary || partner.has_value(); }
};

// Throws toda::data::DatasetError (prefixed by `where`) unless the sample is
// consistent and finite (see above). An empty scan is refused unless
// `allow_empty`: pipeline inputs must hold points (no op makes sense of a
// sweep without any), while an output may have lost them all to a crop.
void check_sample(const Sample& sample, const std::string& where, bool allow_empty = false);

// Recounts every box's num_points on the sample's points.
void recount_box_points(toda::data::Frame& frame);

}  // namespace toda::augment
