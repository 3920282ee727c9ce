#include "model/detector_config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

#include "augment/data/box.h"
#include "augment/data/dataset.h"
#include "augment/data/synth/yaml_fields.h"

namespace toda::model {

namespace {

using toda::data::synth::YamlFields;

// ---- Validation: every value constraint, one message per key. -------------

[[noreturn]] void fail(const std::string& where, const std::string& key, const std::string& message) {
  throw std::invalid_argument(where + ": '" + key + "': " + message);
}

void require(bool ok, const std::string& where, const std::string& key, const std::string& message) {
  if (!ok) fail(where, key, message);
}

std::string show(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void require_positive(double v, const std::string& where, const std::string& key) {
  require(std::isfinite(v) && v > 0, where, key, "must be a positive number, got " + show(v));
}

void require_in(double v, double lo, double hi, const std::string& where, const std::string& key) {
  require(std::isfinite(v) && v >= lo && v <= hi, where, key,
          "must be in [" + show(lo) + ", " + show(hi) + "], got " + show(v));
}

void require_positive_ints(const std::vector<int>& v, const std::string& where, const std::string& key) {
  require(!v.empty(), where, key, "must not be empty");
  for (std::size_t i = 0; i < v.size(); ++i)
    require(v[i] > 0, where, key + "[" + std::to_string(i) + "]", "must be > 0, got " + std::to_string(v[i]));
}

void require_range(const std::array<float, 6>& r, const std::string& where, const std::string& key) {
  for (int a = 0; a < 3; ++a)
    require(std::isfinite(r[a]) && std::isfinite(r[a + 3]) && r[a] < r[a + 3], where, key,
            "min must be below max on every axis ([x_min, y_min, z_min, x_max, y_max, z_max]), axis " +
                std::to_string(a) + " has " + show(r[a]) + " >= " + show(r[a + 3]));
}

void validate_bn(double eps, double momentum, const std::string& where, const std::string& prefix) {
  require_positive(eps, where, prefix + ".bn_eps");
  require(std::isfinite(momentum) && momentum > 0 && momentum <= 1, where, prefix + ".bn_momentum",
          "must be in (0, 1], got " + show(momentum));
}

// Output size of a conv (or transposed conv) level along one axis.
int conv_out(int n, int kernel, int stride, int pad) { return (n + 2 * pad - kernel) / stride + 1; }

// ---- Parsing: types, shapes and unknown keys, with file and line. ---------

bool read_bool(const YamlFields& f, const std::string& key, bool fallback) {
  if (!f.has(key)) return fallback;
  const YAML::Node v = f.node(key);
  if (v.IsScalar()) {
    const std::string& s = v.Scalar();
    if (s == "true" || s == "True" || s == "TRUE") return true;
    if (s == "false" || s == "False" || s == "FALSE") return false;
  }
  f.fail(key, "expected true or false");
}

int read_int(const YamlFields& f, const std::string& key, int fallback) {
  const std::int64_t v = f.integer(key, fallback);
  if (v < -1000000000 || v > 1000000000) f.fail(key, "out of range");
  return static_cast<int>(v);
}

std::vector<int> read_ints(const YamlFields& f, const std::string& key, std::vector<int> fallback) {
  if (!f.has(key)) return fallback;
  const std::vector<double> v = f.numbers(key);
  std::vector<int> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (v[i] != std::floor(v[i]) || std::abs(v[i]) > 1e9)
      f.fail(key, "entry " + std::to_string(i) + " must be a whole number, got " + show(v[i]));
    out.push_back(static_cast<int>(v[i]));
  }
  return out;
}

std::vector<double> read_doubles(const YamlFields& f, const std::string& key, std::vector<double> fallback) {
  return f.has(key) ? f.numbers(key) : fallback;
}

template <std::size_t K, typename T>
std::array<T, K> read_fixed(const YamlFields& f, const std::string& key, std::array<T, K> fallback) {
  if (!f.has(key)) return fallback;
  const std::vector<double> v = f.numbers(key);
  if (v.size() != K)
    f.fail(key, "expected " + std::to_string(K) + " numbers, got " + std::to_string(v.size()));
  std::array<T, K> out{};
  for (std::size_t i = 0; i < K; ++i) out[i] = static_cast<T>(v[i]);
  return out;
}

std::vector<std::vector<std::string>> read_tasks(const YamlFields& f, const std::string& key,
                                                 std::vector<std::vector<std::string>> fallback) {
  if (!f.has(key)) return fallback;
  const YAML::Node v = f.node(key);
  if (!v.IsSequence()) f.fail(key, "expected a list of class-name lists, e.g. [[car], [truck, bus]]");
  std::vector<std::vector<std::string>> tasks;
  for (std::size_t t = 0; t < v.size(); ++t) {
    const YAML::Node task = v[t];
    if (!task.IsSequence()) f.fail(key, "task " + std::to_string(t) + " must be a list of class names");
    std::vector<std::string> names;
    for (std::size_t c = 0; c < task.size(); ++c) {
      if (!task[c].IsScalar()) f.fail(key, "task " + std::to_string(t) + " entry " + std::to_string(c) + " must be a class name");
      names.push_back(task[c].Scalar());
    }
    tasks.push_back(std::move(names));
  }
  return tasks;
}

DetectorConfig parse_tree(const YAML::Node& root, const std::string& where) {
  DetectorConfig c;
  const YamlFields f(root, where);
  f.allow_only({"name", "point_cloud_range", "encoder", "backbone", "head", "targets", "loss", "post_process",
                "optimizer"});
  c.name = f.text("name");
  c.point_cloud_range = read_fixed<6, float>(f, "point_cloud_range", c.point_cloud_range);

  const YamlFields e = f.map("encoder");
  e.allow_only({"pillar_size", "filters", "use_absolute_xyz", "bn_eps", "bn_momentum"});
  c.encoder.pillar_size = read_fixed<2, float>(e, "pillar_size", c.encoder.pillar_size);
  c.encoder.filters = read_ints(e, "filters", c.encoder.filters);
  c.encoder.use_absolute_xyz = read_bool(e, "use_absolute_xyz", c.encoder.use_absolute_xyz);
  c.encoder.bn_eps = e.number("bn_eps", c.encoder.bn_eps);
  c.encoder.bn_momentum = e.number("bn_momentum", c.encoder.bn_momentum);

  const YamlFields b = f.map("backbone");
  b.allow_only({"layer_nums", "layer_strides", "num_filters", "upsample_strides", "num_upsample_filters", "bn_eps",
                "bn_momentum"});
  c.backbone.layer_nums = read_ints(b, "layer_nums", c.backbone.layer_nums);
  c.backbone.layer_strides = read_ints(b, "layer_strides", c.backbone.layer_strides);
  c.backbone.num_filters = read_ints(b, "num_filters", c.backbone.num_filters);
  c.backbone.upsample_strides = read_doubles(b, "upsample_strides", c.backbone.upsample_strides);
  c.backbone.num_upsample_filters = read_ints(b, "num_upsample_filters", c.backbone.num_upsample_filters);
  c.backbone.bn_eps = b.number("bn_eps", c.backbone.bn_eps);
  c.backbone.bn_momentum = b.number("bn_momentum", c.backbone.bn_momentum);

  const YamlFields h = f.map("head");
  h.allow_only({"tasks", "shared_conv_channels", "head_conv_channels", "num_head_convs", "with_velocity",
                "use_bias_before_norm", "heatmap_init_bias", "bn_eps", "bn_momentum"});
  c.head.tasks = read_tasks(h, "tasks", c.head.tasks);
  c.head.shared_conv_channels = read_int(h, "shared_conv_channels", c.head.shared_conv_channels);
  c.head.head_conv_channels = read_int(h, "head_conv_channels", c.head.head_conv_channels);
  c.head.num_head_convs = read_int(h, "num_head_convs", c.head.num_head_convs);
  c.head.with_velocity = read_bool(h, "with_velocity", c.head.with_velocity);
  c.head.use_bias_before_norm = read_bool(h, "use_bias_before_norm", c.head.use_bias_before_norm);
  c.head.heatmap_init_bias = h.number("heatmap_init_bias", c.head.heatmap_init_bias);
  c.head.bn_eps = h.number("bn_eps", c.head.bn_eps);
  c.head.bn_momentum = h.number("bn_momentum", c.head.bn_momentum);

  const YamlFields t = f.map("targets", /*optional=*/true);
  t.allow_only({"out_size_factor", "gaussian_overlap", "min_radius", "max_objects"});
  c.targets.out_size_factor = read_int(t, "out_size_factor", c.targets.out_size_factor);
  c.targets.gaussian_overlap = t.number("gaussian_overlap", c.targets.gaussian_overlap);
  c.targets.min_radius = read_int(t, "min_radius", c.targets.min_radius);
  c.targets.max_objects = read_int(t, "max_objects", c.targets.max_objects);

  const YamlFields l = f.map("loss", /*optional=*/true);
  l.allow_only({"cls_weight", "loc_weight", "code_weights"});
  c.loss.cls_weight = l.number("cls_weight", c.loss.cls_weight);
  c.loss.loc_weight = l.number("loc_weight", c.loss.loc_weight);
  c.loss.code_weights = read_doubles(l, "code_weights", c.loss.code_weights);

  const YamlFields p = f.map("post_process", /*optional=*/true);
  p.allow_only({"max_pre_nms", "score_threshold", "nms_iou_threshold", "max_post_nms", "post_center_range"});
  c.post_process.max_pre_nms = read_int(p, "max_pre_nms", c.post_process.max_pre_nms);
  c.post_process.score_threshold = p.number("score_threshold", c.post_process.score_threshold);
  c.post_process.nms_iou_threshold = p.number("nms_iou_threshold", c.post_process.nms_iou_threshold);
  c.post_process.max_post_nms = read_int(p, "max_post_nms", c.post_process.max_post_nms);
  c.post_process.post_center_range = read_fixed<6, float>(p, "post_center_range", c.post_process.post_center_range);

  const YamlFields o = f.map("optimizer", /*optional=*/true);
  o.allow_only({"lr", "weight_decay", "moms", "pct_start", "div_factor", "final_div_factor", "grad_norm_clip"});
  c.optimizer.lr = o.number("lr", c.optimizer.lr);
  c.optimizer.weight_decay = o.number("weight_decay", c.optimizer.weight_decay);
  c.optimizer.moms = read_fixed<2, double>(o, "moms", c.optimizer.moms);
  c.optimizer.pct_start = o.number("pct_start", c.optimizer.pct_start);
  c.optimizer.div_factor = o.number("div_factor", c.optimizer.div_factor);
  c.optimizer.final_div_factor = o.number("final_div_factor", c.optimizer.final_div_factor);
  c.optimizer.grad_norm_clip = o.number("grad_norm_clip", c.optimizer.grad_norm_clip);
  return c;
}

}  // namespace

std::vector<std::string> DetectorConfig::class_names() const {
  std::vector<std::string> names;
  for (const auto& task : head.tasks) names.insert(names.end(), task.begin(), task.end());
  return names;
}

std::array<int, 2> DetectorConfig::grid_size() const {
  std::array<int, 2> grid{};
  for (int a = 0; a < 2; ++a)
    grid[a] = static_cast<int>(std::lround((point_cloud_range[a + 3] - point_cloud_range[a]) / encoder.pillar_size[a]));
  return grid;
}

std::array<int, 2> DetectorConfig::out_grid_size() const {
  const std::array<int, 2> grid = grid_size();
  return {grid[0] / targets.out_size_factor, grid[1] / targets.out_size_factor};
}

std::array<int, 2> backbone_output_size(const BevBackboneConfig& b, std::array<int, 2> grid,
                                        const std::string& where) {
  const std::size_t levels = b.layer_nums.size();
  require(levels > 0, where, "backbone.layer_nums", "must not be empty");
  for (const auto& [key, n] : {std::pair<const char*, std::size_t>{"backbone.layer_strides", b.layer_strides.size()},
                               {"backbone.num_filters", b.num_filters.size()},
                               {"backbone.upsample_strides", b.upsample_strides.size()},
                               {"backbone.num_upsample_filters", b.num_upsample_filters.size()}})
    require(n == levels, where, key,
            "must have one entry per level (" + std::to_string(levels) + ", as backbone.layer_nums), got " +
                std::to_string(n));
  std::array<int, 2> size = grid;
  std::array<int, 2> out{-1, -1};
  for (std::size_t i = 0; i < levels; ++i) {
    const std::string level = "level " + std::to_string(i);
    require(b.layer_strides[i] >= 1, where, "backbone.layer_strides", level + " must be >= 1");
    const double up = b.upsample_strides[i];
    const bool up_int = up >= 1 && up == std::floor(up);
    const bool down_int = up > 0 && up < 1 && std::abs(1 / up - std::round(1 / up)) < 1e-6;
    require(up_int || down_int, where, "backbone.upsample_strides",
            level + " must be a whole number >= 1 or 1/k for a whole k, got " + show(up));
    std::array<int, 2> level_out{};
    for (int a = 0; a < 2; ++a) {
      size[a] = conv_out(size[a], 3, b.layer_strides[i], 1);  // ZeroPad(1) + 3x3 conv
      require(size[a] >= 1, where, "backbone.layer_strides", level + " shrinks the grid to nothing");
      if (up_int) {
        level_out[a] = size[a] * static_cast<int>(up);
      } else {
        const int k = static_cast<int>(std::lround(1 / up));
        require(size[a] % k == 0, where, "backbone.upsample_strides",
                level + ": its " + std::to_string(size[a]) + " cells do not divide by the down-stride " +
                    std::to_string(k));
        level_out[a] = size[a] / k;
      }
    }
    if (i == 0) out = level_out;
    require(level_out == out, where, "backbone.upsample_strides",
            level + " produces " + std::to_string(level_out[0]) + "x" + std::to_string(level_out[1]) +
                " cells but level 0 produces " + std::to_string(out[0]) + "x" + std::to_string(out[1]) +
                " (the pillar grid " + std::to_string(grid[0]) + "x" + std::to_string(grid[1]) +
                " must divide by every level's total stride)");
  }
  return out;
}

void validate_detector_config(const DetectorConfig& c, const std::string& where) {
  require(!c.name.empty(), where, "name", "must not be empty");
  require_range(c.point_cloud_range, where, "point_cloud_range");

  for (int a = 0; a < 2; ++a) {
    const std::string key = "encoder.pillar_size";
    require_positive(c.encoder.pillar_size[a], where, key);
    const double cells = (c.point_cloud_range[a + 3] - c.point_cloud_range[a]) / c.encoder.pillar_size[a];
    require(std::abs(cells - std::round(cells)) < 1e-3 * std::max(1.0, cells), where, key,
            std::string("the range's ") + (a == 0 ? "x" : "y") + " extent is not a whole number of pillars (" +
                show(cells) + ")");
    require(cells >= 1 && cells <= 1 << 14, where, key, "gives " + show(cells) + " pillars per axis (1 to 16384)");
  }
  require_positive_ints(c.encoder.filters, where, "encoder.filters");
  for (std::size_t i = 0; i + 1 < c.encoder.filters.size(); ++i)
    require(c.encoder.filters[i] % 2 == 0, where, "encoder.filters[" + std::to_string(i) + "]",
            "must be even: a layer before the last outputs half its width per point and concatenates the pillar max");
  validate_bn(c.encoder.bn_eps, c.encoder.bn_momentum, where, "encoder");

  require(!c.backbone.layer_nums.empty(), where, "backbone.layer_nums", "must not be empty");
  for (std::size_t i = 0; i < c.backbone.layer_nums.size(); ++i)
    require(c.backbone.layer_nums[i] >= 0, where, "backbone.layer_nums[" + std::to_string(i) + "]", "must be >= 0");
  require_positive_ints(c.backbone.num_filters, where, "backbone.num_filters");
  require_positive_ints(c.backbone.num_upsample_filters, where, "backbone.num_upsample_filters");
  validate_bn(c.backbone.bn_eps, c.backbone.bn_momentum, where, "backbone");

  require(!c.head.tasks.empty(), where, "head.tasks", "must hold at least one task");
  std::set<std::string> seen;
  for (std::size_t t = 0; t < c.head.tasks.size(); ++t) {
    require(!c.head.tasks[t].empty(), where, "head.tasks", "task " + std::to_string(t) + " has no classes");
    for (const std::string& name : c.head.tasks[t]) {
      try {
        toda::data::parse_object_class(name);
      } catch (const std::invalid_argument&) {
        fail(where, "head.tasks", "unknown class '" + name + "' (expected car, truck, bus, pedestrian, cyclist, sign, other)");
      }
      require(seen.insert(name).second, where, "head.tasks", "class '" + name + "' appears twice");
    }
  }
  require(c.head.shared_conv_channels > 0, where, "head.shared_conv_channels", "must be > 0");
  require(c.head.head_conv_channels > 0, where, "head.head_conv_channels", "must be > 0");
  require(c.head.num_head_convs >= 1, where, "head.num_head_convs", "must be >= 1 (the last conv gives the outputs)");
  require(std::isfinite(c.head.heatmap_init_bias), where, "head.heatmap_init_bias", "must be finite");
  validate_bn(c.head.bn_eps, c.head.bn_momentum, where, "head");

  require(c.targets.out_size_factor >= 1, where, "targets.out_size_factor", "must be >= 1");
  require(c.targets.gaussian_overlap > 0 && c.targets.gaussian_overlap < 1, where, "targets.gaussian_overlap",
          "must be in (0, 1), got " + show(c.targets.gaussian_overlap));
  require(c.targets.min_radius >= 0, where, "targets.min_radius", "must be >= 0");
  require(c.targets.max_objects >= 1, where, "targets.max_objects", "must be >= 1");

  const std::array<int, 2> grid = c.grid_size();
  const std::array<int, 2> out = backbone_output_size(c.backbone, grid, where);
  for (int a = 0; a < 2; ++a)
    require(out[a] * c.targets.out_size_factor == grid[a], where, "targets.out_size_factor",
            "the backbone maps the " + std::to_string(grid[0]) + "x" + std::to_string(grid[1]) + " pillar grid to " +
                std::to_string(out[0]) + "x" + std::to_string(out[1]) + " cells, which is not grid / " +
                std::to_string(c.targets.out_size_factor));

  require(c.loss.cls_weight >= 0 && std::isfinite(c.loss.cls_weight), where, "loss.cls_weight", "must be >= 0");
  require(c.loss.loc_weight >= 0 && std::isfinite(c.loss.loc_weight), where, "loss.loc_weight", "must be >= 0");
  const std::size_t channels = static_cast<std::size_t>(c.regression_channels());
  require(c.loss.code_weights.size() == channels, where, "loss.code_weights",
          "needs " + std::to_string(channels) + " weights (center 2, center_z 1, dim 3, rot 2" +
              (c.head.with_velocity ? ", vel 2" : "") + "), got " + std::to_string(c.loss.code_weights.size()));
  for (double w : c.loss.code_weights)
    require(std::isfinite(w) && w >= 0, where, "loss.code_weights", "weights must be >= 0, got " + show(w));

  require(c.post_process.max_pre_nms >= 1, where, "post_process.max_pre_nms", "must be >= 1");
  require_in(c.post_process.score_threshold, 0, 1, where, "post_process.score_threshold");
  require(c.post_process.nms_iou_threshold > 0 && c.post_process.nms_iou_threshold <= 1, where,
          "post_process.nms_iou_threshold", "must be in (0, 1], got " + show(c.post_process.nms_iou_threshold));
  require(c.post_process.max_post_nms >= 1, where, "post_process.max_post_nms", "must be >= 1");
  require_range(c.post_process.post_center_range, where, "post_process.post_center_range");

  require_positive(c.optimizer.lr, where, "optimizer.lr");
  require(std::isfinite(c.optimizer.weight_decay) && c.optimizer.weight_decay >= 0, where, "optimizer.weight_decay",
          "must be >= 0");
  for (double m : c.optimizer.moms)
    require(std::isfinite(m) && m >= 0 && m < 1, where, "optimizer.moms", "each momentum must be in [0, 1), got " + show(m));
  require(c.optimizer.pct_start > 0 && c.optimizer.pct_start < 1, where, "optimizer.pct_start",
          "must be in (0, 1), got " + show(c.optimizer.pct_start));
  require_positive(c.optimizer.div_factor, where, "optimizer.div_factor");
  require_positive(c.optimizer.final_div_factor, where, "optimizer.final_div_factor");
  require_positive(c.optimizer.grad_norm_clip, where, "optimizer.grad_norm_clip");
}

DetectorConfig parse_detector_config_text(const std::string& yaml_text, const std::string& where) {
  DetectorConfig config;
  try {
    config = parse_tree(toda::data::synth::parse_yaml_text(yaml_text, where), where);
  } catch (const toda::data::DatasetError& e) {
    throw std::invalid_argument(e.what());
  }
  validate_detector_config(config, where);
  return config;
}

DetectorConfig load_detector_config(const std::string& yaml_path) {
  DetectorConfig config;
  try {
    config = parse_tree(toda::data::synth::load_yaml_file(yaml_path), yaml_path);
  } catch (const toda::data::DatasetError& e) {
    throw std::invalid_argument(e.what());
  }
  validate_detector_config(config, yaml_path);
  return config;
}

}  // namespace toda::model
