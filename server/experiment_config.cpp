#include "server/experiment_config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <set>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/experiment_schema.h"
#include "augment/yaml_position.h"
#include "server/experiment_state.h"

namespace toda::server {

namespace {

std::string mark_text(const YAML::Mark& mark) {
  if (mark.is_null()) return "";
  return " at line " + std::to_string(mark.line + 1) + ", column " + std::to_string(mark.column + 1);
}

std::string scalar_text(const YAML::Node& node) {
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a map";
  return "nothing";
}

std::int64_t read_integer(const YAML::Node& node, const std::string& key, std::int64_t lo,
                          std::int64_t hi) {
  std::int64_t value = 0;
  bool ok = node.IsScalar();
  if (ok) {
    try {
      value = node.as<std::int64_t>();
    } catch (const YAML::Exception&) {
      ok = false;
    }
  }
  if (!ok || value < lo || value > hi) {
    throw ConfigError(key, "must be an integer in [" + std::to_string(lo) + ", " +
                               std::to_string(hi) + "], got " + scalar_text(node));
  }
  return value;
}

void check_keys(const YAML::Node& map, const std::string& where, const std::set<std::string>& allowed) {
  for (const auto& kv : map) {
    const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : std::string("?");
    if (!allowed.count(key)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw ConfigError(where + "." + key, "is not a known key (known: " + list + ")");
    }
  }
}

bool is_index(const std::string& s) {
  return !s.empty() && s.size() < 10 &&
         std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

// Sets root[key path] = value, creating maps on the way.
void apply_override(YAML::Node& root, const std::string& override_text, bool without_marks = false) {
  const auto eq = override_text.find('=');
  if (eq == std::string::npos) {
    throw ConfigError(override_text, "override '" + override_text + "' is not key=value");
  }
  const std::string key = override_text.substr(0, eq);
  const std::string text = override_text.substr(eq + 1);
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const auto dot = key.find('.', start);
    parts.push_back(key.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  for (const auto& p : parts) {
    if (p.empty() || std::any_of(p.begin(), p.end(), [](unsigned char c) { return std::isspace(c); })) {
      throw ConfigError(key.empty() ? "override" : key,
                        "override key '" + key + "' has an empty or blank part");
    }
  }

  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(key, "value '" + text + "' is not YAML: " + e.msg);
  }
  if (value.IsNull() && text.find_first_not_of(" \t") == std::string::npos) value = YAML::Node("");
  if (without_marks) value = toda::augment::without_position(value);

  YAML::Node current = root;
  std::string walked;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const std::string& part = parts[i];
    const bool last = i + 1 == parts.size();
    const std::string here = walked.empty() ? "the document" : "'" + walked + "'";
    if (current.IsSequence()) {
      if (!is_index(part) || std::stoul(part) >= current.size()) {
        throw ConfigError(key, here + " is a list of " + std::to_string(current.size()) +
                                   " entries; '" + part + "' is not an index into it");
      }
      const auto index = std::stoul(part);
      if (last) {
        current[index] = value;
      } else {
        YAML::Node next = current[index];
        current.reset(next);
      }
    } else if (current.IsMap() || current.IsNull()) {
      if (last) {
        current[part] = value;
      } else {
        const YAML::Node& view = current;
        const YAML::Node existing = view[part];
        if (!existing.IsDefined() || existing.IsNull()) current[part] = YAML::Node(YAML::NodeType::Map);
        YAML::Node next = current[part];
        current.reset(next);
      }
    } else {
      throw ConfigError(key, here + " is a scalar, so it has no key '" + part + "'");
    }
    walked += (walked.empty() ? "" : ".") + part;
  }
}

StageRequirement read_stage_entry(const YAML::Node& entry, const std::string& key,
                                  const StageRequirement& defaults) {
  StageRequirement r = defaults;
  if (!entry.IsScalar() && !entry.IsMap()) {
    throw ConfigError(key, "must be a stage name or a map with 'stage', got " + scalar_text(entry));
  }
  if (entry.IsMap()) {
    check_keys(entry, key, {"stage", "trainers", "augmenters", "gpus_per_trainer", "steps"});
    if (!entry["stage"]) throw ConfigError(key + ".stage", "is missing");
    if (entry["trainers"]) r.trainers = static_cast<int>(read_integer(entry["trainers"], key + ".trainers", 1, 1024));
    if (entry["augmenters"]) r.augmenters = static_cast<int>(read_integer(entry["augmenters"], key + ".augmenters", 0, 4096));
    if (entry["gpus_per_trainer"]) r.gpus_per_trainer = static_cast<int>(read_integer(entry["gpus_per_trainer"], key + ".gpus_per_trainer", 0, 64));
    if (entry["steps"]) r.steps = read_integer(entry["steps"], key + ".steps", 0, std::int64_t{1} << 40);
  }
  const YAML::Node name_node = entry.IsMap() ? entry["stage"] : entry;
  const auto stage = name_node.IsScalar() ? parse_stage(name_node.Scalar()) : std::nullopt;
  if (!stage) {
    throw ConfigError(entry.IsMap() ? key + ".stage" : key,
                      "must be one of targetmix, pseudo_label, advmix, evaluate, got " +
                          scalar_text(name_node));
  }
  r.stage = *stage;
  return r;
}

}  // namespace

ConfigError::ConfigError(std::string key, const std::string& message)
    : std::invalid_argument("config key '" + key + "': " + message), key_(std::move(key)) {}

ConfigError::ConfigError(Verbatim, std::string key, const std::string& message)
    : std::invalid_argument(message), key_(std::move(key)) {}

ConfigError ConfigError::verbatim(std::string key, const std::string& message) {
  return ConfigError(Verbatim{}, std::move(key), message);
}

namespace {

// The dotted key a schema error names ("file:12: 'stage1.epochs': ..."), or
// "config".
std::string key_of_schema_error(const std::string& message) {
  const auto open = message.find(": '");
  if (open == std::string::npos) return "config";
  const auto close = message.find('\'', open + 3);
  if (close == std::string::npos) return "config";
  return message.substr(open + 3, close - open - 3);
}

// The stage logic's schema (augment/experiment_schema.h) on the document
// with the overrides applied: every key and value, and with a config root
// the merged bases, the required keys and the files it reads. The text is
// parsed afresh (the check merges bases into it) and override values carry
// no line of the file: an error about one names the override instead.
void check_stage_schema(const std::string& yaml_text, const std::vector<std::string>& overrides,
                        const ConfigCheck& check) {
  toda::augment::ExperimentSchemaOptions options;
  options.base_dir = check.config_root;
  options.complete = !check.config_root.empty();
  options.check_files = options.complete || check.absolute_files;
  const std::string& where = check.document_name;
  try {
    YAML::Node doc = YAML::Load(yaml_text);
    for (const auto& o : overrides) apply_override(doc, o, /*without_marks=*/true);
    if (options.complete) doc = toda::augment::merge_experiment_document(doc, where, check.config_root);
    toda::augment::read_experiment_schema(doc, where, options);
  } catch (const toda::data::DatasetError& e) {
    const std::string key = key_of_schema_error(e.what());
    std::string message = e.what();
    for (auto it = overrides.rbegin(); it != overrides.rend(); ++it) {
      if (it->rfind(key + "=", 0) == 0) {
        message += " (set by the override '" + *it + "')";
        break;
      }
    }
    throw ConfigError::verbatim(key, message);
  } catch (const std::invalid_argument& e) {
    throw ConfigError::verbatim("base", e.what());
  }
}

ExperimentConfig parse_checked(const std::string& yaml_text, const std::vector<std::string>& overrides,
                               const ConfigCheck& check) {
  if (yaml_text.find_first_not_of(" \t\r\n") == std::string::npos) {
    throw ConfigError("config", "the config is empty");
  }
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw ConfigError("config", "YAML error" + mark_text(e.mark) + ": " + e.msg);
  }
  if (!root.IsMap()) throw ConfigError("config", "the document must be a YAML map, got " + scalar_text(root));
  for (const auto& o : overrides) apply_override(root, o);

  ExperimentConfig config;
  if (const YAML::Node name = root["name"]) {
    if (!name.IsScalar()) throw ConfigError("name", "must be a string, got " + scalar_text(name));
    config.name = name.Scalar();
  }

  StageRequirement defaults;
  bool augmenters_given = false;
  if (const YAML::Node service = root["service"]) {
    if (!service.IsMap() && !service.IsNull()) {
      throw ConfigError("service", "must be a map, got " + scalar_text(service));
    }
    if (service.IsMap()) {
      check_keys(service, "service", {"trainers", "augmenters", "gpus_per_trainer", "max_attempts"});
      if (service["trainers"]) defaults.trainers = static_cast<int>(read_integer(service["trainers"], "service.trainers", 1, 1024));
      if (service["augmenters"]) {
        defaults.augmenters = static_cast<int>(read_integer(service["augmenters"], "service.augmenters", 0, 4096));
        augmenters_given = true;
      }
      if (service["gpus_per_trainer"]) defaults.gpus_per_trainer = static_cast<int>(read_integer(service["gpus_per_trainer"], "service.gpus_per_trainer", 0, 64));
      if (service["max_attempts"]) config.max_attempts = static_cast<int>(read_integer(service["max_attempts"], "service.max_attempts", 1, 100));
    }
  }
  if (!augmenters_given) defaults.augmenters = defaults.trainers;

  const YAML::Node stages = root["stages"];
  if (!stages || stages.IsNull()) {
    for (const v1::Stage s : canonical_stages()) {
      StageRequirement r = defaults;
      r.stage = s;
      config.stages.push_back(r);
    }
  } else {
    if (!stages.IsSequence()) throw ConfigError("stages", "must be a list, got " + scalar_text(stages));
    for (std::size_t i = 0; i < stages.size(); ++i) {
      config.stages.push_back(read_stage_entry(stages[i], "stages[" + std::to_string(i) + "]", defaults));
    }
  }
  std::vector<v1::Stage> order;
  for (const auto& r : config.stages) order.push_back(r.stage);
  try {
    validate_stage_order(order);
  } catch (const std::invalid_argument& e) {
    throw ConfigError("stages", e.what());
  }
  if (check.stage_schema) check_stage_schema(yaml_text, overrides, check);

  if (overrides.empty()) {
    config.effective_yaml = yaml_text;
  } else {
    YAML::Emitter out;
    out << root;
    config.effective_yaml = std::string(out.c_str()) + "\n";
  }
  return config;
}

}  // namespace

ExperimentConfig parse_experiment_config(const std::string& yaml_text,
                                         const std::vector<std::string>& overrides, const ConfigCheck& check) {
  try {
    return parse_checked(yaml_text, overrides, check);
  } catch (const YAML::Exception& e) {
    // Any yaml-cpp surprise is still the config's fault, never a crash.
    throw ConfigError("config", "YAML error" + mark_text(e.mark) + ": " + e.msg);
  }
}

v1::StagePlan to_proto(const StageRequirement& r) {
  v1::StagePlan p;
  p.set_stage(r.stage);
  p.set_trainers(r.trainers);
  p.set_augmenters(r.augmenters);
  p.set_gpus_per_trainer(r.gpus_per_trainer);
  p.set_steps(r.steps);
  return p;
}

StageRequirement from_proto(const v1::StagePlan& p) {
  StageRequirement r;
  r.stage = p.stage();
  r.trainers = p.trainers();
  r.augmenters = p.augmenters();
  r.gpus_per_trainer = p.gpus_per_trainer();
  r.steps = p.steps();
  return r;
}

}  // namespace toda::server
