// The pipeline's ops on Samples: each wraps one augmentation of augment/
// (distribution_matching, intensity_normalization, global_augment,
// gt_database, target_mix, point_cutmix, point_mixup, range_crop,
// adversarial_points) and keeps the Sample's side channels consistent with
// its frame.
//
// Guarantees, for every op:
//   - point_origin and box_origin stay one per point and per box, and each
//     entry is the origin of the input row or box it came from. Ops that
//     report their rows (TargetMix, Point-CutMix, GT sampling, adversarial,
//     crop, shuffle) are traced exactly; ldm (an ordered subset) and
//     Point-MixUp (a shuffled subset) are traced by value when the input's
//     origins are not all the same, so among bit-identical points of one
//     frame two origins may be swapped;
//   - every box's num_points equals the points inside it afterwards (the
//     global transforms recount; every other op recounts or keeps the
//     point set);
//   - the gradient survives only ops that keep the points as they are
//     (intensity_normalization); any other op drops it, and adversarial
//     consumes it;
//   - a sample mixed with a pseudo-labelled one is pseudo-labelled.
// Draws: each op draws only from `rng` (its own stream) and, for ops with a
// probability, one uniform01 from `gate` before anything else.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "augment/azimuth_sectors.h"
#include "augment/data/sensor_model.h"
#include "augment/global_augment.h"
#include "augment/gt_database.h"
#include "augment/pipeline_config.h"
#include "augment/pipeline_sample.h"
#include "augment/point_cutmix.h"

namespace toda::augment {

// What an op needs besides its parameters, prepared once per pipeline.
struct OpResources {
  std::optional<toda::data::SensorModel> ldm_source, ldm_target;  // ldm
  std::shared_ptr<const GtDatabase> database;                      // gt_sampling
};

// What one op did to one input.
struct OpTrace {
  std::size_t op_index = 0;
  OpType type = OpType::kShuffle;
  InputSlot slot = InputSlot::kPrimary;
  // False when the op's probability said no, or when adversarial met a
  // labelled frame (which it leaves untouched).
  bool applied = true;
  std::uint64_t seed = 0;       // the op's stream (0 for ops that draw nothing)
  std::uint64_t gate_seed = 0;  // its apply-or-skip stream (ops with a probability)
  std::int64_t points_in = 0, points_out = 0;
  std::size_t boxes_in = 0, boxes_out = 0;
  std::vector<AzimuthSector> sectors;       // target_mix, when it mixed
  std::optional<GlobalTransform> transform;  // random_flip / rotation / scaling / translation
  std::optional<double> lambda;              // point_mixup, when it mixed
  std::optional<BevRect> cutmix_rect;        // point_cutmix, when it mixed
  std::int64_t pasted_boxes = 0;             // gt_sampling, target_mix's instance paste
  std::int64_t perturbed_boxes = 0;          // adversarial
};

// Runs `op` on `inputs`: a one-input op transforms inputs.at(slot); a
// two-input op combines the primary with op.with and writes the primary.
// Errors from the wrapped augmentation (bad points, a missing gradient, a
// missing partner) propagate as thrown.
void apply_op(const OpConfig& op, const OpResources& resources, SampleInputs& inputs, InputSlot slot, SampleRng& rng,
              SampleRng& gate, OpTrace& trace);

}  // namespace toda::augment
