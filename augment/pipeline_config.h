// The augmentation pipeline's configuration: a YAML list of named ops with
// their parameters (configs/augment/*.yaml; every op and key is listed in
// configs/augment/README.md), as OpenPCDet's DATA_AUGMENTOR list. This file
// is the one place that reads and writes it, and it holds the op registry
// (names, inputs, random streams).
//
//   description: "..."          # optional
//   sensor_dir: ../sensors      # optional; where sensor names resolve
//   ops:
//     - op: ldm
//       source: waymo_top
//       target: nuscenes_hdl32e
//     - op: random_flip
//       apply_to: [primary, partner]
//     - op: target_mix
//       p_tm: 0.2
//
// Parameters are stored as written (degrees stay degrees), so that
// to_yaml(parse(x)) parses back to the same config and writes the same text.
//
// Guarantees: parse_* returns only validated configs. An unknown op, an
// unknown key, a value of the wrong type, a probability outside [0, 1] or
// any other out-of-range value throws std::invalid_argument naming the file,
// the line, the op's index in the list (ops[i], from 0) and the key. So does
// an order the ops cannot run in: `ldm` after an op that moved or mixed its
// input's points (it needs the scan in its sensor's geometry), and
// `adversarial` after any op that changed its input's points (the
// gradient's rows belong to the scan as loaded). An unreadable file throws
// toda::data::DatasetError.
#pragma once

#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "augment/adversarial_points.h"
#include "augment/data/box.h"
#include "augment/distribution_matching.h"
#include "augment/pipeline_sample.h"
#include "augment/sample_seed.h"
#include "augment/target_mix.h"

namespace toda::augment {

enum class OpType {
  kLdm,
  kIntensityNormalization,
  kRandomFlip,
  kRandomRotation,
  kRandomScaling,
  kRandomTranslation,
  kGtSampling,
  kTargetMix,
  kPointCutMix,
  kPointMixUp,
  kRangeCrop,
  kShuffle,
  kAdversarial,
};

// What the registry knows about each op.
struct OpSpec {
  OpType type;
  const char* name;           // the YAML `op:` value
  bool two_inputs;            // reads `with` as its second frame; writes the primary
  bool uses_rng;              // draws from its own stream
  SeedPurpose purpose;        // that stream's purpose (meaningless when !uses_rng)
  bool has_probability;       // has an apply-or-skip probability (drawn from the gate stream)
  bool keeps_sensor_geometry; // leaves every point where its sensor measured it, adds none
                              // (ldm may follow it: ldm, intensity, range_crop, shuffle)
  bool changes_points;        // changes, adds, removes or reorders points
};

// Every op, in OpType order.
const std::vector<OpSpec>& op_registry();
const OpSpec& op_spec(OpType type);
// nullptr when no op has that name.
const OpSpec* find_op_spec(const std::string& name);

struct LdmParams {
  std::string source;  // a sensor name (resolved in sensor_dir) or a path to a sensor YAML
  std::string target;
  LdmMode mode = LdmMode::kBeamMatching;
  int row_ratio = 0;     // ratio mode; 0 derives it from the sensors
  int column_ratio = 0;  // ratio mode; 0 derives it from the sensors
  int min_points = 1;    // boxes with fewer points after conversion are dropped
  bool shift_mount_height = false;
  bool target_range = false;  // also drop points outside the target's [min_range, max_range]
};

enum class TanhChoice { kAuto, kOn, kOff };  // kAuto: tanh for Waymo frames only
struct IntensityParams {
  TanhChoice tanh = TanhChoice::kAuto;
  bool divide_by_max = true;
};

struct FlipParams {
  bool x = true;   // mirror across the x axis (y -> -y), as OpenPCDet's 'x'
  bool y = true;   // mirror across the y axis (x -> -x)
  double probability = 0.5;  // per axis
};

struct RotationParams {
  double min_deg = -45, max_deg = 45;  // U[min, max) about +z
};

struct ScalingParams {
  double min = 0.9, max = 1.1;  // U[min, max)
};

struct TranslationParams {
  std::array<double, 3> std_m{0.0, 0.0, 0.0};  // N(0, std^2) per axis, metres
};

struct GtSamplingParams {
  toda::data::ObjectClass cls = toda::data::ObjectClass::kCar;
  int count = 2;            // boxes pasted per frame
  int max_candidates = -1;  // candidates tried; -1 means count (OpenPCDet)
  int min_points = 5;       // database entries need at least this many points
};

struct TargetMixParams {
  int k = 3;                 // sectors
  double width_deg = 90;     // sector width w
  double p_tm = 0.2;         // probability of a mixed sample
  bool enhanced = true;      // Enhanced Mix Strategy
  bool paste = true;         // collision-checked instance paste
  bool polar_mix = false;    // ablation: one sector of 180 degrees
  int max_tries = 100;
  int min_points = 0;
  UnmixedSample unmixed = UnmixedSample::kSource;  // what a sample that does not mix is
};

struct PointCutMixParams {
  double probability = 1.0;
  std::array<double, 2> xy_range{108.0, 108.0};
  double min_scale = 0.5, max_scale = 1.0;
  double min_side_ratio = 0.75;
  std::int64_t min_target_points = 10000;
  int max_tries = 100;
};

struct PointMixUpParams {
  double probability = 1.0;      // P_am
  double margin = 0.1;
  std::optional<double> lambda;  // fixed lambda; Beta(2, 2) when absent
};

struct RangeCropParams {
  // x_min, y_min, z_min, x_max, y_max, z_max (the paper's Waymo -> nuScenes range).
  std::array<double, 6> range{-54.0, -54.0, -5.0, 54.0, 54.0, 4.8};
};

struct ShuffleParams {};

struct AdversarialParams {
  double score_threshold = kDefaultScoreThreshold;
  SubsetFractionMode fraction_mode = SubsetFractionMode::kFixed;
  double fraction = 0.5;   // rho for the fixed mode
  int fraction_levels = 10;
  double epsilon = 0.001;
  int min_points_to_remove = 5;
};

using OpParams = std::variant<LdmParams, IntensityParams, FlipParams, RotationParams, ScalingParams,
                              TranslationParams, GtSamplingParams, TargetMixParams, PointCutMixParams,
                              PointMixUpParams, RangeCropParams, ShuffleParams, AdversarialParams>;

struct OpConfig {
  OpType type = OpType::kShuffle;
  // One-input ops: the inputs it runs on, in order (default: primary).
  // Two-input ops: {primary}, the input they write.
  std::vector<InputSlot> apply_to{InputSlot::kPrimary};
  InputSlot with = InputSlot::kPartner;   // two-input ops: the second frame
  std::optional<std::uint64_t> stream;    // explicit stream number (see augment_pipeline.h)
  int line = 0;                           // 1-based YAML line, for messages
  OpParams params = ShuffleParams{};
};

struct PipelineConfig {
  std::string origin;       // the file it came from (or a caller's "<where>")
  std::string base_dir;     // folder relative paths resolve against
  std::string description;
  std::string sensor_dir = "../sensors";  // relative to base_dir unless absolute
  std::vector<OpConfig> ops;

  // The sensor YAML a name or path in an ldm op refers to: a value ending
  // in .yaml or containing '/' is a path (relative to base_dir), anything
  // else <sensor_dir>/<name>.yaml.
  std::string sensor_path(const std::string& name_or_path) const;
};

// `where` names the text in errors; `base_dir` resolves relative paths.
PipelineConfig parse_pipeline_config(const YAML::Node& root, const std::string& where, const std::string& base_dir);
PipelineConfig parse_pipeline_config_text(const std::string& yaml_text, const std::string& where,
                                          const std::string& base_dir);
PipelineConfig load_pipeline_config(const std::string& yaml_path);

// The config as YAML, every key written (defaults included), numbers in the
// shortest form that reads back exactly.
std::string to_yaml(const PipelineConfig& config);

// Whether any op reads or writes the partner input.
bool reads_partner(const PipelineConfig& config);
// Whether any op needs a GT-sampling database (gt_sampling).
bool needs_database(const PipelineConfig& config);

// The stream number of ops[op_index]: its `stream` key, else how many ops
// of the same type come before it.
std::uint64_t op_stream(const PipelineConfig& config, std::size_t op_index);
// How many ops of the same type come before ops[op_index].
std::uint64_t op_ordinal(const PipelineConfig& config, std::size_t op_index);

}  // namespace toda::augment
