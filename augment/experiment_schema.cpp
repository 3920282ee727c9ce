#include "augment/experiment_schema.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/yaml_position.h"

namespace toda::augment {
namespace {

using toda::data::synth::YamlFields;

std::string parent_of(const std::string& path) {
  const std::string parent = std::filesystem::path(path).parent_path().string();
  return parent.empty() ? "." : parent;
}

// `child` over `base`: maps merge key by key, anything else replaces. The
// merge goes into the child, whose nodes keep their lines (for the errors
// of read_experiment_schema, which name the child's file); what comes from
// the base has no line (each base was checked on its own, with its own
// lines, before the merge).
YAML::Node merged(const YAML::Node& base, YAML::Node child) {
  if (!base.IsMap() || !child.IsMap()) return child;
  for (const auto& kv : base) {
    const std::string key = kv.first.as<std::string>();
    const YAML::Node existing = child[key];
    if (existing) {
      child[key] = merged(kv.second, existing);
    } else {
      child[key] = without_position(kv.second);
    }
  }
  return child;
}

ExperimentSchemaOptions keys_present_in(const std::string& base_dir) {
  ExperimentSchemaOptions options;
  options.base_dir = base_dir;
  options.complete = false;
  return options;
}

YAML::Node with_bases(YAML::Node doc, const std::string& where, const std::string& base_dir,
                      std::vector<std::string>& chain) {
  if (!doc.IsMap()) throw toda::data::DatasetError(where + ": an experiment config must be a YAML map");
  // Each file's keys and values first, so that an error names its own file and line.
  read_experiment_schema(doc, where, keys_present_in(base_dir));
  if (!doc["base"]) return doc;
  const std::string base_path = resolve_config_path(base_dir, doc["base"].as<std::string>());
  if (std::find(chain.begin(), chain.end(), base_path) != chain.end()) {
    throw std::invalid_argument(where + ": base chain loops back to " + base_path);
  }
  chain.push_back(base_path);
  YAML::Node base = with_bases(toda::data::synth::load_yaml_file(base_path), base_path, parent_of(base_path), chain);
  doc.remove("base");
  base.remove("base");
  return merged(base, doc);
}

void apply_override(YAML::Node& root, std::string override_text, const std::string& where) {
  // "?a.b=v" applies only when the map a (every parent) already exists.
  const bool only_if_present = !override_text.empty() && override_text[0] == '?';
  if (only_if_present) override_text.erase(0, 1);
  const auto eq = override_text.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw std::invalid_argument(where + ": override '" + override_text + "' is not key=value");
  }
  const std::string key = override_text.substr(0, eq);
  YAML::Node value;
  try {
    value = YAML::Load(override_text.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(where + ": override '" + override_text + "': " + e.what());
  }
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw std::invalid_argument(where + ": override key '" + key + "' has an empty part");
    parts.push_back(p);
  }
  // yaml-cpp nodes are handles: walking with operator[] and assigning the
  // last one writes into the document.
  std::vector<YAML::Node> path{root};
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node next = path.back()[parts[i]];
    if (only_if_present && (!next || !next.IsMap())) return;
    if (next && !next.IsMap()) {
      throw std::invalid_argument(where + ": override '" + key + "': '" + parts[i] + "' is not a map");
    }
    if (!next) path.back()[parts[i]] = YAML::Node(YAML::NodeType::Map);
    path.push_back(path.back()[parts[i]]);
  }
  path.back()[parts.back()] = value;
}

// Reads of one map that, for an incomplete document, skip the required
// keys it lacks (a base may supply them).
class Reader {
 public:
  Reader(YamlFields fields, bool complete) : f(std::move(fields)), complete_(complete) {}

  bool skip(const std::string& key) const { return !complete_ && !f.has(key); }
  std::string required_text(const std::string& key) const { return skip(key) ? std::string() : f.text(key); }
  double required_number(const std::string& key, double placeholder) const {
    return skip(key) ? placeholder : f.number(key);
  }
  // A required nested map; absent in an incomplete document, an empty one.
  Reader map(const std::string& key, bool optional = false) const {
    return Reader(f.map(key, optional || skip(key)), complete_);
  }

  YamlFields f;

 private:
  bool complete_;
};

std::optional<bool> optional_flag(const YamlFields& f, const std::string& key) {
  if (!f.has(key)) return std::nullopt;
  return f.boolean(key, false);
}

double probability(const YamlFields& f, const std::string& key, double fallback) {
  const double v = f.number(key, fallback);
  if (!(v >= 0 && v <= 1)) f.fail(key, "must be in [0, 1], got " + std::to_string(v));
  return v;
}

std::uint64_t seed_value(const YamlFields& f, const std::string& key, std::uint64_t fallback) {
  const std::int64_t v = f.integer(key, static_cast<std::int64_t>(fallback));
  if (v < 0) f.fail(key, "must not be negative");
  return static_cast<std::uint64_t>(v);
}

ExperimentSchemaTraining stage_training(const YamlFields& f) {
  ExperimentSchemaTraining t;
  t.epochs = f.bounded_int("epochs", 1, 1, 100000);
  t.batch_size = f.bounded_int("batch_size", 4, 1, 4096);
  if (f.has("lr")) {
    const double lr = f.number("lr");
    if (!(lr > 0)) f.fail("lr", "must be positive");
    t.lr = lr;
  }
  return t;
}

const std::vector<std::string>& stage_names() {
  static const std::vector<std::string> names{"targetmix", "pseudo_label", "advmix", "evaluate"};
  return names;
}

std::size_t stage_index(const std::string& name) {
  const auto& names = stage_names();
  return static_cast<std::size_t>(std::find(names.begin(), names.end(), name) - names.begin());
}

std::string parse_stage(const YamlFields& f, const YAML::Node& entry, std::size_t i) {
  std::string name;
  try {
    name = entry.IsMap() ? entry["stage"].as<std::string>() : entry.as<std::string>();
  } catch (const YAML::Exception&) {
    f.fail("stages", "entry " + std::to_string(i) + " is not a stage name");
  }
  if (stage_index(name) == stage_names().size()) {
    f.fail("stages", "unknown stage '" + name + "' (expected targetmix, pseudo_label, advmix, evaluate)");
  }
  return name;
}

std::string fraction_tag(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", fraction * 100.0);
  std::string s = buf;
  std::replace(s.begin(), s.end(), '.', 'p');
  return s + "pct";
}

bool runs(const ExperimentSchema& c, const std::string& stage) {
  return std::find(c.stages.begin(), c.stages.end(), stage) != c.stages.end();
}

// Which of the files a config names are checked: with a complete document
// all of them, otherwise only absolute paths (a relative one may resolve in a
// folder this reader does not know).
struct FileCheck {
  bool on = false;
  bool complete = true;
  bool wanted(const std::string& path) const {
    return on && !path.empty() && (complete || std::filesystem::path(path).is_absolute());
  }
};

void require_file(const YamlFields& f, const std::string& key, const std::string& path, bool folder) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  const bool ok = folder ? std::filesystem::is_directory(status) : std::filesystem::is_regular_file(status);
  if (!ok) {
    f.fail(key, (std::filesystem::exists(status) ? std::string(folder ? "is not a folder: " : "is not a file: ")
                                                 : std::string("does not exist: ")) +
                    path);
  }
}

void require_file(const FileCheck& files, const YamlFields& f, const std::string& key, const std::string& path,
                  bool folder) {
  if (files.wanted(path)) require_file(f, key, path, folder);
}

// `kind_known`: the entry's format is known (a partial document may leave it to a base).
void require_dataset_files(const FileCheck& files, const YamlFields& data, const std::string& key,
                           const DatasetEntry& entry, bool kind_known = true) {
  const YamlFields f = data.map(key);
  if (!entry.location.root.empty()) require_file(files, f, "root", entry.location.root, true);
  if (kind_known && entry.location.kind == toda::data::DatasetKind::kNuScenes && !entry.location.split.empty() &&
      entry.location.split != "all") {
    require_file(files, f, "split", entry.location.split, false);
  }
}

// Dataset entries of an incomplete document: whatever keys are present.
void check_partial_dataset_entry(const Reader& data, const std::string& key, const std::string& base_dir,
                                 const FileCheck& files) {
  if (!data.f.has(key) || data.f.node(key).IsNull()) return;
  const YamlFields f = data.f.map(key);
  f.allow_only({"format", "root", "split", "version", "limit"});
  DatasetEntry entry;
  if (f.has("format")) {
    try {
      entry.location.kind = toda::data::parse_dataset_kind(f.text("format"));
    } catch (const std::invalid_argument&) {
      f.fail("format", "expected kitti, nuscenes or waymo, got '" + f.text("format") + "'");
    }
  }
  if (f.has("root") && f.text("root").empty()) f.fail("root", "must not be empty");
  entry.split_as_written = f.text("split", "");
  f.text("version", "");
  if (f.integer("limit", 0) < 0) f.fail("limit", "must not be negative");
  if (f.has("root")) {
    set_dataset_entry_root(entry, resolve_config_path(base_dir, f.text("root")));
    require_dataset_files(files, data.f, key, entry, f.has("format"));
  }
}

}  // namespace

std::string resolve_config_path(const std::string& base_dir, const std::string& path) {
  if (path.empty()) return path;
  const std::filesystem::path p(path);
  if (p.is_absolute() || base_dir.empty()) return path;
  return (std::filesystem::path(base_dir) / p).lexically_normal().string();
}

DatasetEntry read_dataset_entry(const YamlFields& parent, const std::string& key, const std::string& base_dir) {
  const YamlFields f = parent.map(key);
  f.allow_only({"format", "root", "split", "version", "limit"});
  DatasetEntry entry;
  try {
    entry.location.kind = toda::data::parse_dataset_kind(f.text("format"));
  } catch (const std::invalid_argument&) {
    f.fail("format", "expected kitti, nuscenes or waymo, got '" + f.text("format") + "'");
  }
  entry.location.root = resolve_config_path(base_dir, f.text("root"));
  if (entry.location.root.empty()) f.fail("root", "must not be empty");
  entry.split_as_written = f.text("split", "");
  set_dataset_entry_root(entry, entry.location.root);
  entry.location.version = f.text("version", "");
  const std::int64_t limit = f.integer("limit", 0);
  if (limit < 0) f.fail("limit", "must not be negative");
  entry.limit = static_cast<std::size_t>(limit);
  return entry;
}

void set_dataset_entry_root(DatasetEntry& entry, const std::string& root) {
  entry.location.root = root;
  entry.location.split = entry.split_as_written;
  if (entry.location.kind == toda::data::DatasetKind::kNuScenes && !entry.location.split.empty() &&
      entry.location.split != "all") {
    entry.location.split = resolve_config_path(root, entry.location.split);
  }
}

const std::vector<std::string>& stage1_variant_names() {
  static const std::vector<std::string> names{"source_only", "target_only", "co_training", "mix"};
  return names;
}

YAML::Node merge_experiment_document(YAML::Node doc, const std::string& where, const std::string& base_dir,
                                     const std::vector<std::string>& overrides) {
  std::vector<std::string> chain{where};
  YAML::Node root = with_bases(std::move(doc), where, base_dir, chain);
  for (const auto& o : overrides) apply_override(root, o, where);
  return root;
}

ExperimentSchema read_experiment_schema(const YAML::Node& root, const std::string& where,
                                        const ExperimentSchemaOptions& options) {
  const bool complete = options.complete;
  const FileCheck files{options.check_files, complete};
  const std::string& base_dir = options.base_dir;
  if (!root.IsMap()) throw toda::data::DatasetError(where + ": an experiment config must be a YAML map");
  const Reader top(YamlFields(root, where), complete);
  const YamlFields& f = top.f;
  // `base` is allowed only where the reader could not merge it.
  if (complete) {
    f.allow_only({"name", "description", "stages", "service", "model", "data", "labels", "stage1", "pseudo_labels",
                  "stage2", "seed", "device", "bf16", "sync_batchnorm", "loader_threads", "eval_batch_size",
                  "checkpoint_every_steps", "eval_every_epochs", "min_box_points", "output_dir", "compare"});
  } else {
    f.allow_only({"base", "name", "description", "stages", "service", "model", "data", "labels", "stage1",
                  "pseudo_labels", "stage2", "seed", "device", "bf16", "sync_batchnorm", "loader_threads",
                  "eval_batch_size", "checkpoint_every_steps", "eval_every_epochs", "min_box_points", "output_dir",
                  "compare"});
    if (f.has("base")) f.text("base");
  }
  ExperimentSchema c;
  c.name = f.text("name", std::filesystem::path(where).stem().string());
  c.description = f.text("description", "");
  c.model_config = resolve_config_path(base_dir, top.required_text("model"));
  require_file(files, f, "model", c.model_config, false);

  const Reader data = top.map("data");
  data.f.allow_only({"source", "target_train", "target_val"});
  if (complete) {
    if (data.f.has("source") && !data.f.node("source").IsNull()) {
      c.source_data = read_dataset_entry(data.f, "source", base_dir);
    }
    c.target_train = read_dataset_entry(data.f, "target_train", base_dir);
    c.target_val = read_dataset_entry(data.f, "target_val", base_dir);
    if (c.source_data) require_dataset_files(files, data.f, "source", *c.source_data);
    require_dataset_files(files, data.f, "target_train", c.target_train);
    require_dataset_files(files, data.f, "target_val", c.target_val);
  } else {
    for (const char* key : {"source", "target_train", "target_val"}) {
      check_partial_dataset_entry(data, key, base_dir, files);
    }
  }

  const Reader labels = top.map("labels");
  labels.f.allow_only({"fraction", "seed", "split_file"});
  c.label_fraction = labels.required_number("fraction", 0.01);
  if (!(c.label_fraction > 0 && c.label_fraction <= 1)) labels.f.fail("fraction", "must be in (0, 1]");
  c.label_seed = seed_value(labels.f, "seed", 0);

  c.seed = seed_value(f, "seed", 0);
  c.device = f.text("device", "cpu");
  if (c.device != "cpu" && c.device.rfind("cuda", 0) != 0) f.fail("device", "expected cpu, cuda or cuda:N");
  c.bf16 = f.boolean("bf16", true);
  c.sync_batchnorm = f.boolean("sync_batchnorm", true);
  c.loader_threads = f.bounded_int("loader_threads", 1, 0, 256);
  c.eval_batch_size = f.bounded_int("eval_batch_size", 4, 1, 4096);
  c.checkpoint_every_steps = f.bounded_int("checkpoint_every_steps", 0, 0);
  c.eval_every_epochs = f.bounded_int("eval_every_epochs", 0, 0, 1000);
  c.min_box_points = f.bounded_int("min_box_points", 1, 0);
  c.output_dir = resolve_config_path(base_dir, top.required_text("output_dir"));
  if (c.output_dir.empty() && !top.skip("output_dir")) f.fail("output_dir", "must not be empty");
  c.label_split_file = labels.f.has("split_file")
                           ? resolve_config_path(base_dir, labels.f.text("split_file"))
                           : parent_of(c.output_dir) + "/splits/target_" + fraction_tag(c.label_fraction) + "_seed" +
                                 std::to_string(c.label_seed) + ".json";

  const Reader s1r = top.map("stage1");
  const YamlFields& s1 = s1r.f;
  s1.allow_only({"variant", "pipeline", "p_mix", "ldm", "enhanced", "polar_mix", "unmixed_by_index", "epochs",
                 "batch_size", "lr", "checkpoint"});
  if (!s1r.skip("variant")) {
    c.stage1.variant = s1.text("variant");
    const auto& names = stage1_variant_names();
    if (std::find(names.begin(), names.end(), c.stage1.variant) == names.end()) {
      s1.fail("variant", "unknown stage-1 variant '" + c.stage1.variant +
                             "' (expected source_only, target_only, co_training or mix)");
    }
  }
  c.stage1.pipeline = resolve_config_path(base_dir, s1r.required_text("pipeline"));
  require_file(files, s1, "pipeline", c.stage1.pipeline, false);
  if (s1.has("p_mix")) c.stage1.p_mix = probability(s1, "p_mix", 0);
  c.stage1.ldm = optional_flag(s1, "ldm");
  c.stage1.enhanced = optional_flag(s1, "enhanced");
  c.stage1.polar_mix = optional_flag(s1, "polar_mix");
  c.stage1.unmixed_by_index = s1.boolean("unmixed_by_index", true);
  c.stage1.training = stage_training(s1);
  c.stage1.checkpoint = resolve_config_path(base_dir, s1.text("checkpoint", ""));
  if (complete && c.stage1.variant != "target_only" && !c.source_data) {
    s1.fail("variant", c.stage1.variant + " trains on the source, and data.source is missing");
  }
  if (complete && c.stage1.variant != "mix" && c.stage1.p_mix) {
    s1.fail("p_mix", "variant " + c.stage1.variant + " never mixes");
  }

  const YamlFields pl = f.map("pseudo_labels", /*optional=*/true);
  pl.allow_only({"detection_threshold", "nms_iou", "max_boxes", "keep_threshold"});
  c.pseudo_labels.detection_threshold = probability(pl, "detection_threshold", 0.1);
  c.pseudo_labels.nms_iou = probability(pl, "nms_iou", 0.2);
  c.pseudo_labels.max_boxes = pl.bounded_int("max_boxes", 83, 1, 100000);
  c.pseudo_labels.keep_threshold = probability(pl, "keep_threshold", 0.3);

  if (f.has("stage2")) {
    const Reader s2r = top.map("stage2");
    const YamlFields& s2 = s2r.f;
    s2.allow_only({"am_pipeline", "pm_pipeline", "adversarial", "consistency", "mixup", "lambda", "p_am",
                   "labelled_probability", "consistency_term", "match_gate_m2", "epochs", "batch_size", "lr"});
    ExperimentSchema::Stage2 s;
    s.am_pipeline = resolve_config_path(base_dir, s2r.required_text("am_pipeline"));
    s.pm_pipeline = resolve_config_path(base_dir, s2r.required_text("pm_pipeline"));
    require_file(files, s2, "am_pipeline", s.am_pipeline, false);
    require_file(files, s2, "pm_pipeline", s.pm_pipeline, false);
    s.adversarial = s2.boolean("adversarial", true);
    s.consistency = s2.boolean("consistency", true);
    s.mixup = s2.boolean("mixup", true);
    s.lambda = s2.number("lambda", 1.0);
    if (!(s.lambda >= 0)) s2.fail("lambda", "must not be negative");
    if (s2.has("p_am")) s.p_am = probability(s2, "p_am", 0);
    s.labelled_probability = probability(s2, "labelled_probability", 0.3);
    s.consistency_term = s2.text("consistency_term", "paper_l2");
    if (s.consistency_term != "paper_l2" && s.consistency_term != "reference_l1_sq") {
      s2.fail("consistency_term", "expected paper_l2 or reference_l1_sq, got '" + s.consistency_term + "'");
    }
    s.match_gate_m2 = s2.number("match_gate_m2", 1.0);
    if (!(s.match_gate_m2 > 0)) s2.fail("match_gate_m2", "must be positive");
    s.training = stage_training(s2);
    c.stage2 = s;
  }

  if (f.has("stages")) {
    const YAML::Node list = f.node("stages");
    if (!list.IsSequence() || list.size() == 0) f.fail("stages", "expected a non-empty list of stage names");
    for (std::size_t i = 0; i < list.size(); ++i) c.stages.push_back(parse_stage(f, list[i], i));
    for (std::size_t i = 1; i < c.stages.size(); ++i) {
      if (stage_index(c.stages[i]) <= stage_index(c.stages[i - 1])) {
        f.fail("stages", "stages must run in the order targetmix, pseudo_label, advmix, evaluate, each once");
      }
    }
  } else {
    c.stages = {"targetmix"};
    if (c.stage2) c.stages.insert(c.stages.end(), {"pseudo_label", "advmix"});
    c.stages.push_back("evaluate");
  }
  if (complete) {
    if (runs(c, "advmix") && !c.stage2) f.fail("stages", "advmix runs, but there is no stage2 section");
    if (runs(c, "advmix") && !runs(c, "pseudo_label")) f.fail("stages", "advmix needs the pseudo_label stage before it");
    if (c.stage2 && !runs(c, "advmix")) f.fail("stage2", "is set, but the advmix stage does not run");
    if (c.stage2 && c.label_fraction >= 1) labels.f.fail("fraction", "stage 2 needs unlabelled target frames (< 1)");
  }

  const YamlFields cmp = f.map("compare", /*optional=*/true);
  cmp.allow_only({"source_only", "oracle"});
  c.compare_source_only = resolve_config_path(base_dir, cmp.text("source_only", ""));
  c.compare_oracle = resolve_config_path(base_dir, cmp.text("oracle", ""));
  return c;
}

}  // namespace toda::augment
