// FrameSynthesizer: frame `index` of split `split` of a synthetic domain, as a
// toda::data::Frame exactly as that domain's dataset reader would return it.
//
// Determinism: the frame is a pure function of (domain config, split name,
// index). Frames are grouped into sequences of `sequence_length`; the scene
// of sequence q = index / sequence_length is drawn from
// make_sample_rng(domain.seed, split_code(split), q, SeedPurpose::kSynthetic),
// frame index % sequence_length is that scene at time k * frame_interval_s,
// and the ray noise is keyed by (domain.seed, split, index).
//
// One scene, several sensors: a FrameSynthesizer built with `scene_sensors`
// builds every scene for the envelope of its own sensor and those (the
// largest range noise, steepest beam and farthest range, and the longest
// sweep; scene_builder.h). The scene then depends on the domain's seed,
// scene config and materials and on that SET of sensors only, not on which
// of them this synthesizer scans with or on any mount: two synthesizers
// whose domains differ only in `sensor` (and format or frame convention),
// given the same set, scan the very same scenes, with exact point counts
// for each. Without scene_sensors the scene is built for the domain's
// sensor alone (what `toda synth` writes). The config's layout checks
// (synth_config.h) were made with the domain's sensor: a scene sensor with
// more range noise widens the gaps, and a street too narrow for them then
// holds fewer objects.
//
// Output frame (unified frame: x forward, y left, z up):
//   - points in the vehicle frame (Waymo) or the sensor frame (KITTI,
//     nuScenes), with ground_shift_z(format) added to z, firing order;
//     ring = beam (0 on top), time = column / columns of one sweep, in s;
//   - pose = points frame (before the shift) -> scene frame;
//   - one Box3D per labelled object whose centre is within the sensor's max
//     range in the ground plane, including those with 0 points (readers and
//     writers filter; real datasets keep such boxes too); num_points = the
//     number of returned points whose ray hit that object, every one of them
//     inside its box; id = 32 hex digits, stable over the sequence;
//   - ids per format: KITTI "%06d" of first_index(split) + index, nuScenes
//     32-hex sample / scene tokens, Waymo "<context>_<timestamp_us>".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "augment/data/frame.h"
#include "augment/data/synth/raycaster.h"
#include "augment/data/synth/scene.h"
#include "augment/data/synth/scene_builder.h"
#include "augment/data/synth/synth_config.h"

namespace toda::data::synth {

// The number every seed derivation uses for a split name (64-bit FNV-1a).
std::uint64_t split_code(const std::string& split);

// The dataset's own class name for a synthetic object ("Car", "vehicle.car", "TYPE_VEHICLE", ...).
std::string dataset_label(DatasetKind format, ObjectClass cls);

class FrameSynthesizer {
 public:
  static constexpr std::int64_t kMaxFrameIndex = 1000000000;  // keeps timestamps far from overflow

  // Throws std::invalid_argument for a domain no config could have produced
  // (sequence_length < 1, an empty sensor, ...).
  explicit FrameSynthesizer(SynthDomain domain, std::vector<SensorModel> scene_sensors = {});

  const SynthDomain& domain() const { return domain_; }

  // If `point_box` is given, it receives, per point, the index into
  // frame.boxes of the object the point's ray hit, or -1. Throws
  // std::invalid_argument for an index outside [0, kMaxFrameIndex].
  Frame generate(const std::string& split, std::int64_t index, std::vector<std::int32_t>* point_box = nullptr);

  // The scene behind the last generated frame, and its ray statistics.
  const Scene& scene() const { return scene_; }
  const CastStats& last_cast() const { return raycaster_.last_stats(); }

 private:
  SynthDomain domain_;
  ScanEnvelope envelope_;
  double sweep_duration_ = 0;  // the longest sweep among the scene's sensors
  Raycaster raycaster_;
  bool have_scene_ = false;
  std::uint64_t scene_split_ = 0;
  std::int64_t scene_sequence_ = -1;
  Scene scene_;
  SceneState state_;
  std::vector<RayReturn> returns_;
};

// One-shot convenience (builds a FrameSynthesizer).
Frame generate_frame(const SynthDomain& domain, const std::string& split, std::int64_t index);

}  // namespace toda::data::synth
