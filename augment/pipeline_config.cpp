#include "augment/pipeline_config.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "augment/data/dataset.h"

namespace toda::augment {

namespace {

namespace fs = std::filesystem;

// clang-format off
const std::vector<OpSpec> kRegistry = {
  //  type                            name                      two   rng    purpose                          prob   keeps  changes
  {OpType::kLdm,                    "ldm",                     false, false, SeedPurpose::kSampleOrder,        false, true,  true},
  {OpType::kIntensityNormalization, "intensity_normalization", false, false, SeedPurpose::kSampleOrder,        false, true,  false},
  {OpType::kRandomFlip,             "random_flip",             false, true,  SeedPurpose::kRandomFlip,         false, false, true},
  {OpType::kRandomRotation,         "random_rotation",         false, true,  SeedPurpose::kRandomRotation,     false, false, true},
  {OpType::kRandomScaling,          "random_scaling",          false, true,  SeedPurpose::kRandomScaling,      false, false, true},
  {OpType::kRandomTranslation,      "random_translation",      false, true,  SeedPurpose::kRandomTranslation,  false, false, true},
  {OpType::kGtSampling,             "gt_sampling",             false, true,  SeedPurpose::kGtSampling,         false, false, true},
  {OpType::kTargetMix,              "target_mix",              true,  true,  SeedPurpose::kTargetMix,          true,  false, true},
  {OpType::kPointCutMix,            "point_cutmix",            true,  true,  SeedPurpose::kCutMix,             true,  false, true},
  {OpType::kPointMixUp,             "point_mixup",             true,  true,  SeedPurpose::kPointMixUp,         true,  false, true},
  {OpType::kRangeCrop,              "range_crop",              false, false, SeedPurpose::kSampleOrder,        false, true,  true},
  {OpType::kShuffle,                "shuffle",                 false, true,  SeedPurpose::kShuffle,            false, true,  true},
  {OpType::kAdversarial,            "adversarial",             false, true,  SeedPurpose::kAdversarial,        false, false, true},
};
// clang-format on

// ---------------------------------------------------------------- reading

// Typed reads of one op's map. Every failure names file, line, op and key.
class OpReader {
 public:
  OpReader(const YAML::Node& node, std::string origin, std::string op_label)
      : node_(node), origin_(std::move(origin)), label_(std::move(op_label)) {}

  bool has(const std::string& key) const { return static_cast<bool>(node_[key]); }

  [[noreturn]] void fail(const std::string& key, const std::string& message) const {
    const YAML::Node at = key.empty() ? node_ : node_[key];
    const int line = (at ? at.Mark().line : node_.Mark().line) + 1;
    std::string text = origin_ + ":" + std::to_string(line) + ": " + label_;
    if (!key.empty()) text += ": key '" + key + "'";
    throw std::invalid_argument(text + ": " + message);
  }

  double number(const std::string& key, double fallback) const {
    if (!has(key)) return fallback;
    return to_number(key, node_[key]);
  }
  double number_in(const std::string& key, double fallback, double lo, double hi) const {
    const double v = number(key, fallback);
    if (v < lo || v > hi) fail(key, format(v) + " is outside [" + format(lo) + ", " + format(hi) + "]");
    return v;
  }
  double probability(const std::string& key, double fallback) const { return number_in(key, fallback, 0.0, 1.0); }

  std::int64_t integer(const std::string& key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) const {
    if (!has(key)) return fallback;
    const YAML::Node v = node_[key];
    std::int64_t value = 0;
    if (!v.IsScalar()) fail(key, "expected an integer");
    try {
      value = v.as<long long>();
    } catch (const YAML::Exception&) {
      fail(key, "expected an integer, got '" + v.Scalar() + "'");
    }
    if (value < lo || value > hi)
      fail(key, std::to_string(value) + " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return value;
  }

  bool boolean(const std::string& key, bool fallback) const {
    if (!has(key)) return fallback;
    const YAML::Node v = node_[key];
    if (!v.IsScalar()) fail(key, "expected true or false");
    try {
      return v.as<bool>();
    } catch (const YAML::Exception&) {
      fail(key, "expected true or false, got '" + v.Scalar() + "'");
    }
  }

  std::string text(const std::string& key) const {
    if (!has(key)) fail("", "key '" + key + "' is required");
    const YAML::Node v = node_[key];
    if (!v.IsScalar() || v.Scalar().empty()) fail(key, "expected a non-empty string");
    return v.Scalar();
  }
  std::string text(const std::string& key, const std::string& fallback) const { return has(key) ? text(key) : fallback; }

  // One of `choices`.
  std::string choice(const std::string& key, const std::string& fallback, std::initializer_list<const char*> choices) const {
    const std::string v = text(key, fallback);
    std::string list;
    for (const char* c : choices) {
      if (v == c) return v;
      list += (list.empty() ? "" : ", ") + std::string(c);
    }
    fail(key, "'" + v + "' is not one of " + list);
  }

  // A list of exactly `n` numbers.
  std::vector<double> numbers(const std::string& key, std::size_t n) const {
    const YAML::Node v = node_[key];
    if (!v.IsSequence() || v.size() != n) fail(key, "expected a list of " + std::to_string(n) + " numbers");
    std::vector<double> out;
    for (const auto& item : v) out.push_back(to_number(key, item));
    return out;
  }

  // A string, or a list of strings (at least one).
  std::vector<std::string> names(const std::string& key) const {
    const YAML::Node v = node_[key];
    std::vector<std::string> out;
    if (v.IsScalar()) {
      out.push_back(v.Scalar());
    } else if (v.IsSequence() && v.size() > 0) {
      for (const auto& item : v) {
        if (!item.IsScalar()) fail(key, "expected a name or a list of names");
        out.push_back(item.Scalar());
      }
    } else {
      fail(key, "expected a name or a non-empty list of names");
    }
    return out;
  }

  void allow_only(const std::vector<std::string>& allowed) const {
    for (const auto& kv : node_) {
      const std::string key = kv.first.Scalar();
      if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      fail(key, "unknown key (this op takes: " + list + ")");
    }
  }

  static std::string format(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
  }

 private:
  double to_number(const std::string& key, const YAML::Node& v) const {
    if (!v.IsScalar()) fail(key, "expected a number");
    double value = 0;
    try {
      value = v.as<double>();
    } catch (const YAML::Exception&) {
      fail(key, "expected a number, got '" + v.Scalar() + "'");
    }
    if (!std::isfinite(value)) fail(key, "expected a finite number, got '" + v.Scalar() + "'");
    return value;
  }

  YAML::Node node_;
  std::string origin_;
  std::string label_;
};

LdmParams read_ldm(const OpReader& r) {
  LdmParams p;
  p.source = r.text("source");
  p.target = r.text("target");
  p.mode = r.choice("mode", "beam_matching", {"beam_matching", "ratio"}) == "ratio" ? LdmMode::kRatio
                                                                                   : LdmMode::kBeamMatching;
  p.row_ratio = static_cast<int>(r.integer("row_ratio", 0, 0, 1024));
  p.column_ratio = static_cast<int>(r.integer("column_ratio", 0, 0, 1024));
  p.min_points = static_cast<int>(r.integer("min_points", 1, 0, 1000000));
  p.shift_mount_height = r.boolean("shift_mount_height", false);
  p.target_range = r.boolean("target_range", false);
  return p;
}

IntensityParams read_intensity(const OpReader& r) {
  IntensityParams p;
  const std::string t = r.text("tanh", "auto");
  if (t == "auto") {
    p.tanh = TanhChoice::kAuto;
  } else {
    p.tanh = r.boolean("tanh", false) ? TanhChoice::kOn : TanhChoice::kOff;
  }
  p.divide_by_max = r.boolean("divide_by_max", true);
  return p;
}

FlipParams read_flip(const OpReader& r) {
  FlipParams p;
  if (r.has("axes")) {
    p.x = p.y = false;
    for (const auto& axis : r.names("axes")) {
      if (axis == "x" && !p.x) {
        p.x = true;
      } else if (axis == "y" && !p.y) {
        p.y = true;
      } else {
        r.fail("axes", "'" + axis + "' is not x or y, or is listed twice");
      }
    }
  }
  p.probability = r.probability("probability", 0.5);
  return p;
}

RotationParams read_rotation(const OpReader& r) {
  RotationParams p;
  if (r.has("range_deg")) {
    const auto v = r.numbers("range_deg", 2);
    p.min_deg = v[0];
    p.max_deg = v[1];
  }
  if (p.min_deg > p.max_deg || p.min_deg < -180 || p.max_deg > 180)
    r.fail("range_deg", "expected [min, max] with -180 <= min <= max <= 180");
  return p;
}

ScalingParams read_scaling(const OpReader& r) {
  ScalingParams p;
  if (r.has("range")) {
    const auto v = r.numbers("range", 2);
    p.min = v[0];
    p.max = v[1];
  }
  if (!(p.min > 0) || p.min > p.max) r.fail("range", "expected [min, max] with 0 < min <= max");
  return p;
}

TranslationParams read_translation(const OpReader& r) {
  TranslationParams p;
  if (r.has("std")) {
    const auto v = r.numbers("std", 3);
    for (int i = 0; i < 3; ++i) {
      if (v[static_cast<std::size_t>(i)] < 0) r.fail("std", "standard deviations must be >= 0");
      p.std_m[static_cast<std::size_t>(i)] = v[static_cast<std::size_t>(i)];
    }
  }
  return p;
}

GtSamplingParams read_gt_sampling(const OpReader& r) {
  GtSamplingParams p;
  const std::string cls = r.text("class", "car");
  try {
    p.cls = toda::data::parse_object_class(cls);
  } catch (const std::invalid_argument& e) {
    r.fail("class", e.what());
  }
  p.count = static_cast<int>(r.integer("count", 2, 0, 1000));
  p.max_candidates = static_cast<int>(r.integer("max_candidates", -1, -1, 100000));
  if (p.max_candidates >= 0 && p.max_candidates < p.count)
    r.fail("max_candidates", "must be -1 (count) or at least count (" + std::to_string(p.count) + ")");
  p.min_points = static_cast<int>(r.integer("min_points", 5, 0, 1000000));
  return p;
}

TargetMixParams read_target_mix(const OpReader& r) {
  TargetMixParams p;
  p.k = static_cast<int>(r.integer("k", 3, 1, 64));
  p.width_deg = r.number("width_deg", 90);
  if (!(p.width_deg > 0 && p.width_deg <= 360)) r.fail("width_deg", "must lie in (0, 360]");
  p.p_tm = r.probability("p_tm", 0.2);
  p.enhanced = r.boolean("enhanced", true);
  p.paste = r.boolean("paste", true);
  p.polar_mix = r.boolean("polar_mix", false);
  p.max_tries = static_cast<int>(r.integer("max_tries", 100, 1, 100000));
  p.min_points = static_cast<int>(r.integer("min_points", 0, 0, 1000000));
  p.unmixed = r.choice("unmixed", "source", {"source", "target"}) == "target" ? UnmixedSample::kTarget
                                                                              : UnmixedSample::kSource;
  return p;
}

PointCutMixParams read_point_cutmix(const OpReader& r) {
  PointCutMixParams p;
  p.probability = r.probability("probability", 1.0);
  if (r.has("xy_range")) {
    const auto v = r.numbers("xy_range", 2);
    if (!(v[0] > 0 && v[1] > 0)) r.fail("xy_range", "extents must be > 0");
    p.xy_range = {v[0], v[1]};
  }
  if (r.has("scale")) {
    const auto v = r.numbers("scale", 2);
    p.min_scale = v[0];
    p.max_scale = v[1];
  }
  if (!(p.min_scale > 0) || p.min_scale > p.max_scale || p.max_scale > 1)
    r.fail("scale", "expected [min, max] with 0 < min <= max <= 1");
  p.min_side_ratio = r.number("min_side_ratio", 0.75);
  if (!(p.min_side_ratio > 0 && p.min_side_ratio <= 1)) r.fail("min_side_ratio", "must lie in (0, 1]");
  p.min_target_points = r.integer("min_target_points", 10000, 0, INT64_MAX);
  p.max_tries = static_cast<int>(r.integer("max_tries", 100, 1, 100000));
  return p;
}

PointMixUpParams read_point_mixup(const OpReader& r) {
  PointMixUpParams p;
  p.probability = r.probability("probability", 1.0);
  p.margin = r.number_in("margin", 0.1, 0.0, 10.0);
  if (r.has("lambda")) p.lambda = r.probability("lambda", 0.5);
  return p;
}

RangeCropParams read_range_crop(const OpReader& r) {
  RangeCropParams p;
  if (r.has("range")) {
    const auto v = r.numbers("range", 6);
    std::copy(v.begin(), v.end(), p.range.begin());
  }
  for (int a = 0; a < 3; ++a)
    if (!(p.range[static_cast<std::size_t>(a)] < p.range[static_cast<std::size_t>(a + 3)]))
      r.fail("range", "expected [x_min, y_min, z_min, x_max, y_max, z_max] with each min < max");
  return p;
}

AdversarialParams read_adversarial(const OpReader& r) {
  AdversarialParams p;
  p.score_threshold = r.probability("score_threshold", kDefaultScoreThreshold);
  p.fraction_mode = r.choice("fraction_mode", "fixed", {"fixed", "uniform_grid"}) == "uniform_grid"
                        ? SubsetFractionMode::kUniformGrid
                        : SubsetFractionMode::kFixed;
  p.fraction = r.number("fraction", 0.5);
  if (!(p.fraction > 0 && p.fraction <= 1)) r.fail("fraction", "must lie in (0, 1]");
  p.fraction_levels = static_cast<int>(r.integer("fraction_levels", 10, 1, 100000));
  p.epsilon = r.number_in("epsilon", 0.001, 0.0, 10.0);
  p.min_points_to_remove = static_cast<int>(r.integer("min_points_to_remove", 5, 0, 1000000));
  return p;
}

// The op-specific keys, in the order to_yaml writes them.
std::vector<std::string> op_keys(OpType type) {
  switch (type) {
    case OpType::kLdm: return {"source", "target", "mode", "row_ratio", "column_ratio", "min_points", "shift_mount_height",
                             "target_range"};
    case OpType::kIntensityNormalization: return {"tanh", "divide_by_max"};
    case OpType::kRandomFlip: return {"axes", "probability"};
    case OpType::kRandomRotation: return {"range_deg"};
    case OpType::kRandomScaling: return {"range"};
    case OpType::kRandomTranslation: return {"std"};
    case OpType::kGtSampling: return {"class", "count", "max_candidates", "min_points"};
    case OpType::kTargetMix:
      return {"k", "width_deg", "p_tm", "enhanced", "paste", "polar_mix", "max_tries", "min_points", "unmixed"};
    case OpType::kPointCutMix:
      return {"probability", "xy_range", "scale", "min_side_ratio", "min_target_points", "max_tries"};
    case OpType::kPointMixUp: return {"probability", "margin", "lambda"};
    case OpType::kRangeCrop: return {"range"};
    case OpType::kShuffle: return {};
    case OpType::kAdversarial:
      return {"score_threshold", "fraction_mode", "fraction", "fraction_levels", "epsilon", "min_points_to_remove"};
  }
  return {};
}

OpParams read_params(OpType type, const OpReader& r) {
  switch (type) {
    case OpType::kLdm: return read_ldm(r);
    case OpType::kIntensityNormalization: return read_intensity(r);
    case OpType::kRandomFlip: return read_flip(r);
    case OpType::kRandomRotation: return read_rotation(r);
    case OpType::kRandomScaling: return read_scaling(r);
    case OpType::kRandomTranslation: return read_translation(r);
    case OpType::kGtSampling: return read_gt_sampling(r);
    case OpType::kTargetMix: return read_target_mix(r);
    case OpType::kPointCutMix: return read_point_cutmix(r);
    case OpType::kPointMixUp: return read_point_mixup(r);
    case OpType::kRangeCrop: return read_range_crop(r);
    case OpType::kShuffle: return ShuffleParams{};
    case OpType::kAdversarial: return read_adversarial(r);
  }
  return ShuffleParams{};
}

OpConfig read_op(const YAML::Node& node, std::size_t index, const std::string& origin) {
  const std::string at = "ops[" + std::to_string(index) + "]";
  if (!node.IsMap()) {
    throw std::invalid_argument(origin + ":" + std::to_string(node.Mark().line + 1) + ": " + at +
                                ": expected a map with an 'op' key");
  }
  OpReader head(node, origin, at);
  const std::string name = head.text("op");
  const OpSpec* spec = find_op_spec(name);
  if (!spec) {
    std::string list;
    for (const auto& s : op_registry()) list += (list.empty() ? "" : ", ") + std::string(s.name);
    head.fail("op", "unknown op '" + name + "' (known: " + list + ")");
  }
  const OpReader r(node, origin, at + " (" + name + ")");
  std::vector<std::string> allowed{"op", "stream"};
  allowed.push_back(spec->two_inputs ? "with" : "apply_to");
  for (const auto& k : op_keys(spec->type)) allowed.push_back(k);
  r.allow_only(allowed);

  OpConfig op;
  op.type = spec->type;
  op.line = node.Mark().line + 1;
  if (spec->two_inputs) {
    if (r.has("with") && r.text("with") != "partner")
      r.fail("with", "'" + r.text("with") + "' is not an input this op can read (expected partner)");
  } else if (r.has("apply_to")) {
    op.apply_to.clear();
    for (const auto& n : r.names("apply_to")) {
      InputSlot slot;
      try {
        slot = parse_input_slot(n);
      } catch (const std::invalid_argument& e) {
        r.fail("apply_to", e.what());
      }
      if (std::find(op.apply_to.begin(), op.apply_to.end(), slot) != op.apply_to.end())
        r.fail("apply_to", "'" + n + "' is listed twice");
      op.apply_to.push_back(slot);
    }
  }
  if (r.has("stream")) op.stream = static_cast<std::uint64_t>(r.integer("stream", 0, 0, INT64_MAX));
  op.params = read_params(spec->type, r);
  return op;
}

// ldm needs its input as the sensor measured it; adversarial needs the
// points its gradient rows belong to.
void check_order(const PipelineConfig& config) {
  std::optional<std::size_t> reshaped[2], changed[2];
  auto fail = [&](std::size_t i, std::size_t before, InputSlot slot, const std::string& why) {
    const auto& op = config.ops[i];
    throw std::invalid_argument(config.origin + ":" + std::to_string(op.line) + ": ops[" + std::to_string(i) + "] (" +
                                op_spec(op.type).name + ") on " + to_string(slot) + " must come before ops[" +
                                std::to_string(before) + "] (" + op_spec(config.ops[before].type).name + "): " + why);
  };
  for (std::size_t i = 0; i < config.ops.size(); ++i) {
    const OpConfig& op = config.ops[i];
    const OpSpec& spec = op_spec(op.type);
    for (InputSlot slot : op.apply_to) {
      const int s = static_cast<int>(slot);
      if (op.type == OpType::kLdm && reshaped[s])
        fail(i, *reshaped[s], slot, "LiDAR distribution matching needs the scan in its sensor's geometry");
      if (op.type == OpType::kAdversarial && changed[s])
        fail(i, *changed[s], slot, "the gradient's rows belong to the points as loaded");
      if (!spec.keeps_sensor_geometry && !reshaped[s]) reshaped[s] = i;
      if (spec.changes_points && !changed[s]) changed[s] = i;
    }
  }
}

// ---------------------------------------------------------------- writing

// The shortest decimal form that reads back to exactly `v`.
std::string number_text(double v) {
  char buf[64];
  for (int precision = 1; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

void emit_numbers(YAML::Emitter& out, const char* key, const double* v, std::size_t n) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (std::size_t i = 0; i < n; ++i) out << number_text(v[i]);
  out << YAML::EndSeq;
}

template <typename T>
void emit(YAML::Emitter& out, const char* key, const T& value) {
  out << YAML::Key << key << YAML::Value << value;
}
void emit_number(YAML::Emitter& out, const char* key, double value) { emit(out, key, number_text(value)); }

void emit_params(YAML::Emitter& out, const OpParams& params) {
  std::visit(
      [&](const auto& p) {
        using P = std::decay_t<decltype(p)>;
        if constexpr (std::is_same_v<P, LdmParams>) {
          emit(out, "source", p.source);
          emit(out, "target", p.target);
          emit(out, "mode", p.mode == LdmMode::kRatio ? "ratio" : "beam_matching");
          emit(out, "row_ratio", p.row_ratio);
          emit(out, "column_ratio", p.column_ratio);
          emit(out, "min_points", p.min_points);
          emit(out, "shift_mount_height", p.shift_mount_height);
          emit(out, "target_range", p.target_range);
        } else if constexpr (std::is_same_v<P, IntensityParams>) {
          emit(out, "tanh", p.tanh == TanhChoice::kAuto ? "auto" : (p.tanh == TanhChoice::kOn ? "true" : "false"));
          emit(out, "divide_by_max", p.divide_by_max);
        } else if constexpr (std::is_same_v<P, FlipParams>) {
          out << YAML::Key << "axes" << YAML::Value << YAML::Flow << YAML::BeginSeq;
          if (p.x) out << "x";
          if (p.y) out << "y";
          out << YAML::EndSeq;
          emit_number(out, "probability", p.probability);
        } else if constexpr (std::is_same_v<P, RotationParams>) {
          const double v[2] = {p.min_deg, p.max_deg};
          emit_numbers(out, "range_deg", v, 2);
        } else if constexpr (std::is_same_v<P, ScalingParams>) {
          const double v[2] = {p.min, p.max};
          emit_numbers(out, "range", v, 2);
        } else if constexpr (std::is_same_v<P, TranslationParams>) {
          emit_numbers(out, "std", p.std_m.data(), 3);
        } else if constexpr (std::is_same_v<P, GtSamplingParams>) {
          emit(out, "class", toda::data::to_string(p.cls));
          emit(out, "count", p.count);
          emit(out, "max_candidates", p.max_candidates);
          emit(out, "min_points", p.min_points);
        } else if constexpr (std::is_same_v<P, TargetMixParams>) {
          emit(out, "k", p.k);
          emit_number(out, "width_deg", p.width_deg);
          emit_number(out, "p_tm", p.p_tm);
          emit(out, "enhanced", p.enhanced);
          emit(out, "paste", p.paste);
          emit(out, "polar_mix", p.polar_mix);
          emit(out, "max_tries", p.max_tries);
          emit(out, "min_points", p.min_points);
          emit(out, "unmixed", p.unmixed == UnmixedSample::kTarget ? "target" : "source");
        } else if constexpr (std::is_same_v<P, PointCutMixParams>) {
          emit_number(out, "probability", p.probability);
          emit_numbers(out, "xy_range", p.xy_range.data(), 2);
          const double v[2] = {p.min_scale, p.max_scale};
          emit_numbers(out, "scale", v, 2);
          emit_number(out, "min_side_ratio", p.min_side_ratio);
          emit(out, "min_target_points", static_cast<long long>(p.min_target_points));
          emit(out, "max_tries", p.max_tries);
        } else if constexpr (std::is_same_v<P, PointMixUpParams>) {
          emit_number(out, "probability", p.probability);
          emit_number(out, "margin", p.margin);
          if (p.lambda) emit_number(out, "lambda", *p.lambda);
        } else if constexpr (std::is_same_v<P, RangeCropParams>) {
          emit_numbers(out, "range", p.range.data(), 6);
        } else if constexpr (std::is_same_v<P, ShuffleParams>) {
        } else if constexpr (std::is_same_v<P, AdversarialParams>) {
          emit_number(out, "score_threshold", p.score_threshold);
          emit(out, "fraction_mode", p.fraction_mode == SubsetFractionMode::kUniformGrid ? "uniform_grid" : "fixed");
          emit_number(out, "fraction", p.fraction);
          emit(out, "fraction_levels", p.fraction_levels);
          emit_number(out, "epsilon", p.epsilon);
          emit(out, "min_points_to_remove", p.min_points_to_remove);
        }
      },
      params);
}

}  // namespace

const std::vector<OpSpec>& op_registry() { return kRegistry; }

const OpSpec& op_spec(OpType type) { return kRegistry[static_cast<std::size_t>(type)]; }

const OpSpec* find_op_spec(const std::string& name) {
  for (const auto& s : kRegistry)
    if (name == s.name) return &s;
  return nullptr;
}

std::string PipelineConfig::sensor_path(const std::string& name_or_path) const {
  const bool is_path = name_or_path.find('/') != std::string::npos ||
                       (name_or_path.size() > 5 && name_or_path.compare(name_or_path.size() - 5, 5, ".yaml") == 0);
  const fs::path base(base_dir.empty() ? "." : base_dir);
  if (is_path) {
    const fs::path p(name_or_path);
    return (p.is_absolute() ? p : base / p).lexically_normal().string();
  }
  const fs::path dir(sensor_dir);
  return ((dir.is_absolute() ? dir : base / dir) / (name_or_path + ".yaml")).lexically_normal().string();
}

PipelineConfig parse_pipeline_config(const YAML::Node& root, const std::string& where, const std::string& base_dir) {
  PipelineConfig config;
  config.origin = where;
  config.base_dir = base_dir;
  if (!root.IsMap()) throw std::invalid_argument(where + ": expected a map with an 'ops' list");
  OpReader top(root, where, "pipeline");
  top.allow_only({"description", "sensor_dir", "ops"});
  config.description = root["description"] ? top.text("description") : "";
  config.sensor_dir = top.text("sensor_dir", config.sensor_dir);
  const YAML::Node ops = root["ops"];
  if (!ops || !ops.IsSequence() || ops.size() == 0) top.fail("ops", "expected a non-empty list of ops");
  for (std::size_t i = 0; i < ops.size(); ++i) config.ops.push_back(read_op(ops[i], i, where));
  check_order(config);
  return config;
}

PipelineConfig parse_pipeline_config_text(const std::string& yaml_text, const std::string& where,
                                          const std::string& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(where + ":" + std::to_string(e.mark.line + 1) + ": malformed YAML: " + e.msg);
  }
  return parse_pipeline_config(root, where, base_dir);
}

PipelineConfig load_pipeline_config(const std::string& yaml_path) {
  std::ifstream in(yaml_path, std::ios::binary);
  if (!in) throw toda::data::DatasetError(yaml_path + ": cannot open the pipeline config");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw toda::data::DatasetError(yaml_path + ": read failed");
  const std::string base = fs::path(yaml_path).parent_path().string();
  return parse_pipeline_config_text(text.str(), yaml_path, base.empty() ? "." : base);
}

std::string to_yaml(const PipelineConfig& config) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  if (!config.description.empty()) emit(out, "description", config.description);
  emit(out, "sensor_dir", config.sensor_dir);
  out << YAML::Key << "ops" << YAML::Value << YAML::BeginSeq;
  for (const OpConfig& op : config.ops) {
    const OpSpec& spec = op_spec(op.type);
    out << YAML::BeginMap;
    emit(out, "op", spec.name);
    if (spec.two_inputs) {
      emit(out, "with", to_string(op.with));
    } else {
      out << YAML::Key << "apply_to" << YAML::Value << YAML::Flow << YAML::BeginSeq;
      for (InputSlot s : op.apply_to) out << to_string(s);
      out << YAML::EndSeq;
    }
    if (op.stream) emit(out, "stream", static_cast<unsigned long long>(*op.stream));
    emit_params(out, op.params);
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

bool reads_partner(const PipelineConfig& config) {
  for (const auto& op : config.ops) {
    if (op_spec(op.type).two_inputs && op.with == InputSlot::kPartner) return true;
    for (InputSlot s : op.apply_to)
      if (s == InputSlot::kPartner) return true;
  }
  return false;
}

bool needs_database(const PipelineConfig& config) {
  for (const auto& op : config.ops)
    if (op.type == OpType::kGtSampling) return true;
  return false;
}

std::uint64_t op_ordinal(const PipelineConfig& config, std::size_t op_index) {
  std::uint64_t n = 0;
  for (std::size_t i = 0; i < op_index && i < config.ops.size(); ++i)
    n += config.ops[i].type == config.ops[op_index].type ? 1 : 0;
  return n;
}

std::uint64_t op_stream(const PipelineConfig& config, std::size_t op_index) {
  const auto& op = config.ops.at(op_index);
  return op.stream ? *op.stream : op_ordinal(config, op_index);
}

}  // namespace toda::augment
