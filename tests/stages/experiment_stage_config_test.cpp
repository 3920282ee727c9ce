#include "worker/stages/experiment_config.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "augment/data/dataset.h"
#include "experiment_test_support.h"

namespace toda::stages {
namespace {

using namespace toda::stages::testing;

std::string experiments_dir() { return source_path("configs/experiments"); }

ExperimentConfig load(const std::string& name, const std::vector<std::string>& overrides = {}) {
  return load_experiment_config(experiments_dir() + "/" + name + ".yaml", overrides);
}

// The message of what `f` throws (any std::exception); a failure if nothing.
template <typename F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  ADD_FAILURE() << "no exception";
  return "";
}

const std::string kMinimal =
    "model: m.yaml\n"
    "data:\n"
    "  source: {format: waymo, root: src, split: train}\n"
    "  target_train: {format: nuscenes, root: tgt, split: splits/train.txt}\n"
    "  target_val: {format: nuscenes, root: tgt, split: splits/val.txt, limit: 5}\n"
    "labels: {fraction: 0.01}\n"
    "stage1: {variant: mix, pipeline: p.yaml, epochs: 3}\n"
    "output_dir: runs/x\n";

ExperimentConfig parse(const std::string& text, const std::vector<std::string>& overrides = {}) {
  return parse_experiment_config_text(text, "exp.yaml", "/base", overrides);
}

TEST(ExperimentConfig, TodaMergesItsBases) {
  const ExperimentConfig c = load("toda");
  EXPECT_EQ(c.name, "toda");
  ASSERT_TRUE(c.stage2);
  EXPECT_TRUE(c.stage2->adversarial && c.stage2->consistency && c.stage2->mixup);
  EXPECT_DOUBLE_EQ(c.stage2->lambda, 1.0);
  EXPECT_EQ(c.stage2->consistency_term, toda::model::ConsistencyTerm::kPaperL2);
  EXPECT_EQ(c.stage1.variant, Stage1Variant::kMix);
  ASSERT_TRUE(c.stage1.p_mix);
  EXPECT_DOUBLE_EQ(*c.stage1.p_mix, 0.2);
  EXPECT_EQ(c.stage1.training.epochs, 20);
  EXPECT_EQ(c.stages, (std::vector<ExperimentStage>{ExperimentStage::kTargetMix, ExperimentStage::kPseudoLabel,
                                                    ExperimentStage::kAdvMix, ExperimentStage::kEvaluate}));
  EXPECT_DOUBLE_EQ(c.label_fraction, 0.01);
  EXPECT_DOUBLE_EQ(c.pseudo_labels.keep_threshold, 0.3);
  EXPECT_EQ(c.pseudo_labels.max_boxes, 83);
  ASSERT_TRUE(c.source_data);
  EXPECT_EQ(c.source_data->location.kind, toda::data::DatasetKind::kWaymo);
  EXPECT_EQ(c.target_train.location.split, source_path("data/synth/w2n/target/splits/train.txt"));
  EXPECT_EQ(c.model_config, source_path("configs/models/centerpoint_pillar_nuscenes.yaml"));
  EXPECT_EQ(c.output_dir, source_path("runs/experiments/toda"));
  EXPECT_EQ(c.label_split_file, source_path("runs/experiments/splits/target_1pct_seed0.json"));
  EXPECT_EQ(c.compare_oracle, source_path("runs/experiments/oracle/results.json"));
  EXPECT_EQ(pseudo_label_artifact_path(c), c.output_dir + "/pseudo_label/pseudo_labels.todapl");
}

TEST(ExperimentConfig, EveryShippedExperimentLoads) {
  for (const char* name : {"toda", "source_only", "target_only", "co_training", "ssda3d", "oracle", "cutmix", "polar",
                           "polar_enhanced", "polar_enhanced_matching", "adv", "adv_cons", "adv_cons_mixup",
                           "demo_small"}) {
    SCOPED_TRACE(name);
    const ExperimentConfig c = load(name);
    EXPECT_EQ(c.name, name);
    EXPECT_TRUE(c.runs(ExperimentStage::kEvaluate));
  }
  EXPECT_FALSE(load("source_only").stage2);
  EXPECT_FALSE(load("target_only").source_data);
  EXPECT_DOUBLE_EQ(load("oracle").label_fraction, 1.0);
  const ExperimentConfig ssda3d = load("ssda3d");
  EXPECT_FALSE(ssda3d.stage2->adversarial);
  EXPECT_FALSE(ssda3d.stage2->consistency);
  EXPECT_TRUE(ssda3d.stage2->mixup);
  const ExperimentConfig polar = load("polar");
  EXPECT_EQ(polar.stage1.switches.polar_mix, std::optional<bool>(true));
  EXPECT_EQ(polar.stage1.switches.enhanced, std::optional<bool>(false));
  EXPECT_EQ(polar.stage1.switches.ldm, std::optional<bool>(false));
  EXPECT_EQ(load("polar_enhanced_matching").stage1.switches.ldm, std::optional<bool>(true));
  EXPECT_FALSE(load("adv").stage1.checkpoint.empty());
  EXPECT_FALSE(load("adv").stage2->consistency);
  EXPECT_TRUE(load("adv_cons").stage2->consistency);
  EXPECT_FALSE(load("adv_cons").stage2->mixup);
}

TEST(ExperimentConfig, Overrides) {
  const ExperimentConfig c = load("toda", {"stage1.epochs=3", "labels.fraction=0.05", "stage2.lambda=0.1",
                                           "data.target_val.limit=7", "device=cuda"});
  EXPECT_EQ(c.stage1.training.epochs, 3);
  EXPECT_DOUBLE_EQ(c.label_fraction, 0.05);
  EXPECT_DOUBLE_EQ(c.stage2->lambda, 0.1);
  EXPECT_EQ(c.target_val.limit, 7u);
  EXPECT_EQ(c.device, "cuda");
  EXPECT_EQ(c.label_split_file, source_path("runs/experiments/splits/target_5pct_seed0.json"));
  // '?' applies only where the parent exists.
  const ExperimentConfig so = load("source_only", {"?stage2.epochs=2", "?data.source.limit=3"});
  EXPECT_FALSE(so.stage2);
  EXPECT_EQ(so.source_data->limit, 3u);
  const ExperimentConfig to = load("target_only", {"?data.source.limit=3"});
  EXPECT_FALSE(to.source_data);
  EXPECT_THROW(load("toda", {"stage1.epochs"}), std::invalid_argument);
  EXPECT_THROW(load("toda", {"=3"}), std::invalid_argument);
  EXPECT_THROW(load("toda", {"stage1.epochs.x=3"}), std::invalid_argument);
  EXPECT_THROW(load("source_only", {"stage2.epochs=2"}), toda::data::DatasetError);  // stage2 without advmix keys
}

TEST(ExperimentConfig, MinimalTextDefaults) {
  const ExperimentConfig c = parse(kMinimal);
  EXPECT_EQ(c.name, "exp");
  EXPECT_EQ(c.stages, (std::vector<ExperimentStage>{ExperimentStage::kTargetMix, ExperimentStage::kEvaluate}));
  EXPECT_EQ(c.model_config, "/base/m.yaml");
  EXPECT_EQ(c.target_val.limit, 5u);
  EXPECT_EQ(c.target_train.location.split, "/base/tgt/splits/train.txt");
  EXPECT_EQ(c.stage1.training.batch_size, 4);
  EXPECT_FALSE(c.stage1.p_mix);
  EXPECT_EQ(c.device, "cpu");
  EXPECT_EQ(c.eval_every_epochs, 0);  // only the evaluate stage evaluates
  EXPECT_EQ(parse(kMinimal, {"eval_every_epochs=2"}).eval_every_epochs, 2);
  // The service's keys are tolerated.
  EXPECT_NO_THROW(parse(kMinimal + "service: {trainers: 2}\nstages: [targetmix, evaluate]\n"));
}

TEST(ExperimentConfig, ErrorsNameFileLineAndKey) {
  std::string m = message_of([] { parse(kMinimal + "stage1x: 3\n"); });
  EXPECT_NE(m.find("exp.yaml"), std::string::npos) << m;
  EXPECT_NE(m.find("stage1x"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"stage1.epoch=3"}); });  // a typo of epochs
  EXPECT_NE(m.find("epoch"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"stage1.variant=cutmix"}); });
  EXPECT_NE(m.find("stage1.variant"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"labels.fraction=0"}); });
  EXPECT_NE(m.find("labels.fraction"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"stage1.epochs=0"}); });
  EXPECT_NE(m.find("stage1.epochs"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"stage1.variant=co_training", "stage1.p_mix=0.2"}); });
  EXPECT_NE(m.find("p_mix"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"stages=[advmix, evaluate]"}); });
  EXPECT_NE(m.find("stages"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"stages=[evaluate, targetmix]"}); });
  EXPECT_NE(m.find("order"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"eval_every_epochs=-1"}); });
  EXPECT_NE(m.find("eval_every_epochs"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"device=tpu"}); });
  EXPECT_NE(m.find("device"), std::string::npos) << m;
  m = message_of([] { parse("model: m.yaml\n"); });
  EXPECT_NE(m.find("data"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal + "stage2: {am_pipeline: a, pm_pipeline: b, consistency_term: l3}\n"); });
  EXPECT_NE(m.find("consistency_term"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal + "stage2: {am_pipeline: a, pm_pipeline: b}\n", {"labels.fraction=1"}); });
  EXPECT_NE(m.find("unlabelled"), std::string::npos) << m;
  m = message_of([] { parse(kMinimal, {"data.source=null", "stage1.variant=co_training"}); });
  EXPECT_NE(m.find("data.source"), std::string::npos) << m;
  m = message_of([] { parse("model: [1\n"); });
  EXPECT_NE(m.find("exp.yaml"), std::string::npos) << m;
  EXPECT_THROW(load_experiment_config(experiments_dir() + "/no_such.yaml"), toda::data::DatasetError);
}

TEST(ExperimentConfig, BaseChains) {
  ScratchFolder dir("experiment_config");
  {
    std::ofstream(dir.path + "/a.yaml") << kMinimal << "seed: 5\n";
    std::ofstream(dir.path + "/b.yaml") << "base: a.yaml\nseed: 6\nstage1: {epochs: 9}\n";
    std::ofstream(dir.path + "/loop1.yaml") << "base: loop2.yaml\n";
    std::ofstream(dir.path + "/loop2.yaml") << "base: loop1.yaml\n";
  }
  const ExperimentConfig b = load_experiment_config(dir.path + "/b.yaml");
  EXPECT_EQ(b.seed, 6u);
  EXPECT_EQ(b.stage1.training.epochs, 9);              // nested maps merge ...
  EXPECT_EQ(b.stage1.variant, Stage1Variant::kMix);    // ... keeping the base's other keys
  EXPECT_EQ(b.model_config, std::filesystem::path(dir.path + "/m.yaml").lexically_normal().string());
  EXPECT_THROW(load_experiment_config(dir.path + "/loop1.yaml"), std::invalid_argument);
}

// The schema (augment/experiment_schema.h, which the coordinator applies at
// submission too) checks each file of a base chain on its own, so that an
// error names the file and the line it is on, not the file that was loaded
// (whose merged copy used to put every key on line 1).
TEST(ExperimentConfig, AnErrorInABaseNamesTheBaseFileAndItsLine) {
  ScratchFolder dir("experiment_config_base_error");
  {
    std::ofstream(dir.path + "/a.yaml") << kMinimal << "seed: 5\nstage_2: {epochs: 1}\n";  // line 10
    std::ofstream(dir.path + "/b.yaml") << "base: a.yaml\nseed: 6\n\nstage1: {epochs: 0}\n";
    std::ofstream(dir.path + "/c.yaml") << "base: b.yaml\n";
  }
  const std::string folder = std::filesystem::path(dir.path).lexically_normal().string();  // as bases resolve
  std::string m = message_of([&] { load_experiment_config(dir.path + "/c.yaml"); });
  EXPECT_NE(m.find(folder + "/b.yaml:4: 'stage1.epochs'"), std::string::npos) << m;
  std::ofstream(dir.path + "/b.yaml") << "base: a.yaml\nseed: 6\n";
  m = message_of([&] { load_experiment_config(dir.path + "/c.yaml"); });
  EXPECT_NE(m.find(folder + "/a.yaml:10: 'stage_2'"), std::string::npos) << m;
  // An error of the loaded file keeps its line after the merge.
  std::ofstream(dir.path + "/a.yaml") << kMinimal;
  std::ofstream(dir.path + "/c.yaml") << "base: b.yaml\n\nstage1:\n  batch_size: 0\n";
  m = message_of([&] { load_experiment_config(dir.path + "/c.yaml"); });
  EXPECT_NE(m.find(dir.path + "/c.yaml:4: 'stage1.batch_size'"), std::string::npos) << m;
}

}  // namespace
}  // namespace toda::stages
