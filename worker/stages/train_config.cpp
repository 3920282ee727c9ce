#include "worker/stages/train_config.h"

#include <filesystem>
#include <fstream>
#include <sstream>
#include <limits>

#include "augment/data/dataset.h"
#include "augment/data/synth/yaml_fields.h"

namespace toda::stages {

using toda::data::synth::YamlFields;

TrainConfig parse_train_config_text(const std::string& yaml_text, const std::string& where,
                                    const std::string& base_dir) {
  const YAML::Node root = toda::data::synth::parse_yaml_text(yaml_text, where);
  const YamlFields f(root, where);
  f.allow_only({"model", "train", "val", "augment", "min_box_points", "epochs", "batch_size", "lr", "seed", "device",
                "bf16", "loader_threads", "checkpoint_every_steps", "eval_every_epochs", "eval_batch_size",
                "output_dir", "progress_every_steps"});
  TrainConfig c;
  c.source = where;
  c.model_config = resolve_config_path(base_dir, f.text("model"));
  c.train = parse_dataset_spec(f, "train", base_dir);
  if (f.has("val")) c.val = parse_dataset_spec(f, "val", base_dir);
  c.augment = resolve_config_path(base_dir, f.text("augment", ""));
  c.min_box_points = f.bounded_int("min_box_points", 1, 0);
  if (f.has("lr")) {
    const double lr = f.number("lr");
    if (!(lr > 0)) f.fail("lr", "must be positive");
    c.lr = lr;
  }
  TrainerOptions& t = c.trainer;
  t.stage = "train";
  t.epochs = f.bounded_int("epochs", 1, 1);
  t.batch_size = f.bounded_int("batch_size", 4, 1);
  const std::int64_t seed = f.integer("seed", 0);
  if (seed < 0) f.fail("seed", "must not be negative");
  t.seed = static_cast<std::uint64_t>(seed);
  t.device = f.text("device", "cpu");
  if (!(t.device == "cpu" || t.device == "cuda" || t.device.rfind("cuda:", 0) == 0))
    f.fail("device", "expected cpu, cuda or cuda:N, got '" + t.device + "'");
  t.bf16 = f.boolean("bf16", true);
  t.loader_threads = f.bounded_int("loader_threads", 1, 0, 64);
  t.checkpoint_every_steps = f.bounded_int("checkpoint_every_steps", 0, 0);
  t.eval_every_epochs = f.bounded_int("eval_every_epochs", 0, 0);
  t.progress_every_steps = f.bounded_int("progress_every_steps", 10, 1);
  c.evaluation.batch_size = f.bounded_int("eval_batch_size", 4, 1);
  c.evaluation.bf16_autocast = t.bf16;
  c.output_dir = resolve_config_path(base_dir, f.text("output_dir"));
  if (c.output_dir.empty()) f.fail("output_dir", "must not be empty");
  t.checkpoint_dir = checkpoint_dir_of(c);
  t.log_path = training_log_of(c);
  return c;
}

TrainConfig load_train_config(const std::string& yaml_path) {
  std::ifstream in(yaml_path);
  if (!in) throw toda::data::DatasetError(yaml_path + ": cannot read the training config");
  std::ostringstream text;
  text << in.rdbuf();
  const std::string base = std::filesystem::path(yaml_path).parent_path().string();
  return parse_train_config_text(text.str(), yaml_path, base.empty() ? "." : base);
}

std::string checkpoint_dir_of(const TrainConfig& config) { return config.output_dir + "/checkpoints"; }
std::string training_log_of(const TrainConfig& config) { return config.output_dir + "/train.jsonl"; }
std::string metrics_path_of(const TrainConfig& config) { return config.output_dir + "/metrics.json"; }

}  // namespace toda::stages
