// The training config: every key read, defaults, paths resolved against the
// file's folder, the shipped configs load, and every bad input is an error
// naming the file, the line and the key.
#include "worker/stages/train_config.h"

#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "augment/data/dataset.h"
#include "model/detector_config.h"

namespace toda::stages {
namespace {

const char* kFull = R"(model: ../models/m.yaml
train: {format: waymo, root: data/src, split: train, limit: 12}
val:
  format: nuscenes
  root: /abs/target
  split: all
  version: v1.0-mini
augment: aug.yaml
min_box_points: 3
epochs: 7
batch_size: 6
lr: 0.002
seed: 11
device: cuda:1
bf16: false
loader_threads: 3
checkpoint_every_steps: 50
eval_every_epochs: 2
eval_batch_size: 5
progress_every_steps: 4
output_dir: out/run
)";

std::string error_of(const std::string& text) {
  try {
    parse_train_config_text(text, "cfg.yaml", "/base");
  } catch (const data::DatasetError& e) {
    return e.what();
  }
  return "no error";
}

bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

TEST(TrainConfig, ReadsEveryKey) {
  const TrainConfig c = parse_train_config_text(kFull, "cfg.yaml", "/base/configs/train");
  EXPECT_EQ(c.source, "cfg.yaml");
  EXPECT_EQ(c.model_config, "/base/configs/models/m.yaml");
  EXPECT_EQ(c.train.location.kind, data::DatasetKind::kWaymo);
  EXPECT_EQ(c.train.location.root, "/base/configs/train/data/src");
  EXPECT_EQ(c.train.location.split, "train");
  EXPECT_EQ(c.train.limit, 12u);
  ASSERT_TRUE(c.val.has_value());
  EXPECT_EQ(c.val->location.kind, data::DatasetKind::kNuScenes);
  EXPECT_EQ(c.val->location.root, "/abs/target");
  EXPECT_EQ(c.val->location.version, "v1.0-mini");
  EXPECT_EQ(c.val->limit, 0u);
  EXPECT_EQ(c.augment, "/base/configs/train/aug.yaml");
  EXPECT_EQ(c.min_box_points, 3);
  ASSERT_TRUE(c.lr.has_value());
  EXPECT_DOUBLE_EQ(*c.lr, 0.002);
  EXPECT_EQ(c.trainer.epochs, 7);
  EXPECT_EQ(c.trainer.batch_size, 6);
  EXPECT_EQ(c.trainer.seed, 11u);
  EXPECT_EQ(c.trainer.device, "cuda:1");
  EXPECT_FALSE(c.trainer.bf16);
  EXPECT_FALSE(c.evaluation.bf16_autocast);
  EXPECT_EQ(c.trainer.loader_threads, 3);
  EXPECT_EQ(c.trainer.checkpoint_every_steps, 50);
  EXPECT_EQ(c.trainer.eval_every_epochs, 2);
  EXPECT_EQ(c.trainer.progress_every_steps, 4);
  EXPECT_EQ(c.evaluation.batch_size, 5);
  EXPECT_EQ(c.output_dir, "/base/configs/train/out/run");
  EXPECT_EQ(c.trainer.checkpoint_dir, "/base/configs/train/out/run/checkpoints");
  EXPECT_EQ(c.trainer.log_path, "/base/configs/train/out/run/train.jsonl");
  EXPECT_EQ(metrics_path_of(c), "/base/configs/train/out/run/metrics.json");
}

TEST(TrainConfig, ANuScenesSplitFileResolvesAgainstItsDataroot) {
  const std::string text =
      "model: m.yaml\n"
      "train: {format: nuscenes, root: data/tgt, split: splits/train.txt}\n"
      "val: {format: nuscenes, root: data/tgt, split: /abs/val.txt}\n"
      "output_dir: out\n";
  const TrainConfig c = parse_train_config_text(text, "cfg.yaml", "/base");
  EXPECT_EQ(c.train.location.root, "/base/data/tgt");
  EXPECT_EQ(c.train.location.split, "/base/data/tgt/splits/train.txt");
  ASSERT_TRUE(c.val.has_value());
  EXPECT_EQ(c.val->location.split, "/abs/val.txt");
  // A --train-root override carries the relative split file to the new root.
  DatasetSpec moved = c.train;
  set_dataset_root(moved, "/elsewhere/tgt");
  EXPECT_EQ(moved.location.root, "/elsewhere/tgt");
  EXPECT_EQ(moved.location.split, "/elsewhere/tgt/splits/train.txt");
  DatasetSpec absolute = *c.val;
  set_dataset_root(absolute, "/elsewhere/tgt");
  EXPECT_EQ(absolute.location.split, "/abs/val.txt");
  // A KITTI split is a name (ImageSets/<split>.txt), never a path.
  const TrainConfig k = parse_train_config_text(
      "model: m.yaml\ntrain: {format: kitti, root: kitti, split: val}\noutput_dir: out\n", "cfg.yaml", "/base");
  EXPECT_EQ(k.train.location.split, "val");
}

TEST(TrainConfig, HasDefaults) {
  const TrainConfig c = parse_train_config_text(
      "model: m.yaml\ntrain: {format: kitti, root: k, split: train}\noutput_dir: o\n", "cfg.yaml", "/b");
  EXPECT_FALSE(c.val.has_value());
  EXPECT_TRUE(c.augment.empty());
  EXPECT_FALSE(c.lr.has_value());
  EXPECT_EQ(c.min_box_points, 1);
  EXPECT_EQ(c.trainer.epochs, 1);
  EXPECT_EQ(c.trainer.batch_size, 4);
  EXPECT_EQ(c.trainer.device, "cpu");
  EXPECT_TRUE(c.trainer.bf16);
  EXPECT_EQ(c.trainer.loader_threads, 1);
  EXPECT_EQ(c.trainer.checkpoint_every_steps, 0);
  EXPECT_FALSE(c.trainer.resume);
}

TEST(TrainConfig, BadInputNamesTheFileLineAndKey) {
  const std::string base = "model: m.yaml\ntrain: {format: kitti, root: k}\noutput_dir: o\n";
  std::string e = error_of(base + "epoch: 3\n");  // a typo
  EXPECT_TRUE(has(e, "cfg.yaml")) << e;
  EXPECT_TRUE(has(e, "epoch")) << e;
  e = error_of(base + "epochs: 0\n");
  EXPECT_TRUE(has(e, "cfg.yaml:4")) << e;
  EXPECT_TRUE(has(e, "epochs")) << e;
  e = error_of(base + "batch_size: two\n");
  EXPECT_TRUE(has(e, "batch_size")) << e;
  e = error_of(base + "device: tpu\n");
  EXPECT_TRUE(has(e, "device")) << e;
  EXPECT_TRUE(has(e, "tpu")) << e;
  e = error_of(base + "lr: -1\n");
  EXPECT_TRUE(has(e, "lr")) << e;
  e = error_of(base + "bf16: maybe\n");
  EXPECT_TRUE(has(e, "bf16")) << e;
  e = error_of(base + "seed: -2\n");
  EXPECT_TRUE(has(e, "seed")) << e;
  e = error_of("train: {format: kitti, root: k}\noutput_dir: o\n");
  EXPECT_TRUE(has(e, "model")) << e;
  e = error_of("model: m.yaml\ntrain: {format: lyft, root: k}\noutput_dir: o\n");
  EXPECT_TRUE(has(e, "cfg.yaml:2")) << e;
  EXPECT_TRUE(has(e, "train.format")) << e;
  e = error_of("model: m.yaml\ntrain: {format: kitti, root: k, spilt: x}\noutput_dir: o\n");
  EXPECT_TRUE(has(e, "spilt")) << e;
  e = error_of("model: m.yaml\ntrain: {format: kitti, root: k, limit: -1}\noutput_dir: o\n");
  EXPECT_TRUE(has(e, "limit")) << e;
  e = error_of("model: m.yaml\ntrain: {format: kitti, root: k}\n");
  EXPECT_TRUE(has(e, "output_dir")) << e;
  e = error_of("model: m.yaml\ntrain: [1, 2\n");
  EXPECT_TRUE(has(e, "cfg.yaml")) << e;
  e = error_of("- just\n- a list\n");
  EXPECT_TRUE(has(e, "cfg.yaml")) << e;
  EXPECT_THROW(load_train_config("/nonexistent/train.yaml"), data::DatasetError);
}

TEST(TrainConfig, TheShippedConfigsLoadAndNameFilesThatExist) {
  for (const char* name : {"synthetic_source_tiny.yaml", "synthetic_source.yaml"}) {
    const std::string path = std::string(TODA_SOURCE_DIR) + "/configs/train/" + name;
    const TrainConfig c = load_train_config(path);
    EXPECT_NO_THROW(model::load_detector_config(c.model_config)) << name;
    EXPECT_TRUE(std::ifstream(c.augment).good()) << c.augment;
    EXPECT_TRUE(c.val.has_value()) << name;
    EXPECT_EQ(c.train.location.kind, data::DatasetKind::kWaymo);
    EXPECT_GE(c.trainer.epochs, 1);
  }
}

}  // namespace
}  // namespace toda::stages
