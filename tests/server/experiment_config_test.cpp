#include "server/experiment_config.h"

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

namespace toda::server {
namespace {

// The key of the ConfigError that `f` throws; a test failure if none.
template <typename F>
std::string error_key(F&& f, std::string* message = nullptr) {
  try {
    f();
  } catch (const ConfigError& e) {
    if (message) *message = e.what();
    return e.key();
  }
  ADD_FAILURE() << "no ConfigError";
  return "";
}

std::vector<v1::Stage> stages_of(const ExperimentConfig& c) {
  std::vector<v1::Stage> out;
  for (const auto& s : c.stages) out.push_back(s.stage);
  return out;
}

const char* kConfig = R"(# a comment the workers keep
name: toda_w2n_1pct
seed: 7
service:
  trainers: 2
  augmenters: 4
  max_attempts: 5
targetmix:
  p_tm: 0.2
)";

TEST(ExperimentConfig, DefaultsRunEveryStage) {
  const auto c = parse_experiment_config("seed: 1\n", {});
  EXPECT_EQ(stages_of(c), (std::vector<v1::Stage>{v1::STAGE_TARGETMIX, v1::STAGE_PSEUDO_LABEL, v1::STAGE_ADVMIX,
                                                  v1::STAGE_EVALUATE}));
  for (const auto& s : c.stages) {
    EXPECT_EQ(s.trainers, 1);
    EXPECT_EQ(s.augmenters, 1);  // defaults to the trainer count
    EXPECT_EQ(s.gpus_per_trainer, 0);
    EXPECT_EQ(s.steps, 0);
  }
  EXPECT_EQ(c.max_attempts, 3);
  EXPECT_EQ(c.name, "");
}

TEST(ExperimentConfig, ReadsServiceKeysAndKeepsTheTextWithoutOverrides) {
  const auto c = parse_experiment_config(kConfig, {});
  EXPECT_EQ(c.name, "toda_w2n_1pct");
  EXPECT_EQ(c.max_attempts, 5);
  ASSERT_EQ(c.stages.size(), 4u);
  EXPECT_EQ(c.stages[2].trainers, 2);
  EXPECT_EQ(c.stages[2].augmenters, 4);
  EXPECT_EQ(c.effective_yaml, kConfig);  // byte for byte, comments included
}

TEST(ExperimentConfig, SourceOnlyStagesWithPerStageNeeds) {
  const auto c = parse_experiment_config(
      "service: {trainers: 4}\n"
      "stages:\n"
      "  - targetmix\n"
      "  - {stage: evaluate, trainers: 1, augmenters: 0, steps: 10}\n",
      {});
  ASSERT_EQ(stages_of(c), (std::vector<v1::Stage>{v1::STAGE_TARGETMIX, v1::STAGE_EVALUATE}));
  EXPECT_EQ(c.stages[0].trainers, 4);
  EXPECT_EQ(c.stages[0].augmenters, 4);
  EXPECT_EQ(c.stages[1].trainers, 1);
  EXPECT_EQ(c.stages[1].augmenters, 0);
  EXPECT_EQ(c.stages[1].steps, 10);
}

TEST(ExperimentConfig, OverridesSetNestedKeysListsAndIndices) {
  const auto c = parse_experiment_config(kConfig, {"service.trainers=3", "targetmix.p_tm=0.5",
                                                   "new.deep.key=[1, 2]", "stages=[targetmix, evaluate]",
                                                   "stages.1=evaluate", "name="});
  EXPECT_EQ(c.stages.size(), 2u);
  EXPECT_EQ(c.stages[0].trainers, 3);
  EXPECT_EQ(c.name, "");
  const YAML::Node effective = YAML::Load(c.effective_yaml);
  EXPECT_DOUBLE_EQ(effective["targetmix"]["p_tm"].as<double>(), 0.5);
  EXPECT_EQ(effective["new"]["deep"]["key"][1].as<int>(), 2);
  EXPECT_EQ(effective["seed"].as<int>(), 7);  // untouched keys survive
  EXPECT_EQ(effective["service"]["augmenters"].as<int>(), 4);
  // Overrides apply in order: the last one wins.
  const auto c2 = parse_experiment_config(kConfig, {"service.trainers=3", "service.trainers=6"});
  EXPECT_EQ(c2.stages[0].trainers, 6);
}

TEST(ExperimentConfig, ErrorsNameTheKey) {
  std::string message;
  EXPECT_EQ(error_key([] { parse_experiment_config("", {}); }), "config");
  EXPECT_EQ(error_key([] { parse_experiment_config("   \n", {}); }), "config");
  EXPECT_EQ(error_key([&] { parse_experiment_config("a: [1, 2\n", {}); }, &message), "config");
  EXPECT_NE(message.find("line"), std::string::npos) << message;
  EXPECT_EQ(error_key([] { parse_experiment_config("- a\n- b\n", {}); }), "config");
  EXPECT_EQ(error_key([] { parse_experiment_config("service: {trainers: zero}\n", {}); }), "service.trainers");
  EXPECT_EQ(error_key([] { parse_experiment_config("service: {trainers: 0}\n", {}); }), "service.trainers");
  EXPECT_EQ(error_key([] { parse_experiment_config("service: {trainers: 1.5}\n", {}); }), "service.trainers");
  EXPECT_EQ(error_key([] { parse_experiment_config("service: {augmenters: -1}\n", {}); }), "service.augmenters");
  EXPECT_EQ(error_key([] { parse_experiment_config("service: {trainer: 2}\n", {}); }), "service.trainer");
  EXPECT_EQ(error_key([] { parse_experiment_config("service: 3\n", {}); }), "service");
  EXPECT_EQ(error_key([] { parse_experiment_config("name: [a]\n", {}); }), "name");
  EXPECT_EQ(error_key([] { parse_experiment_config("stages: targetmix\n", {}); }), "stages");
  EXPECT_EQ(error_key([] { parse_experiment_config("stages: [targetmix, mixup]\n", {}); }), "stages[1]");
  EXPECT_EQ(error_key([] { parse_experiment_config("stages: [{trainers: 2}]\n", {}); }), "stages[0].stage");
  EXPECT_EQ(error_key([] { parse_experiment_config("stages: [{stage: advmix, gpus: 1}]\n", {}); }),
            "stages[0].gpus");
  EXPECT_EQ(error_key([] { parse_experiment_config("stages: [evaluate, targetmix]\n", {}); }), "stages");
  EXPECT_EQ(error_key([] { parse_experiment_config("stages: [targetmix, advmix]\n", {}); }), "stages");
  EXPECT_EQ(error_key([] { parse_experiment_config("stages: []\n", {}); }), "stages");
  // Overrides.
  EXPECT_EQ(error_key([] { parse_experiment_config(kConfig, {"service.trainers"}); }), "service.trainers");
  EXPECT_EQ(error_key([] { parse_experiment_config(kConfig, {"=3"}); }), "override");
  EXPECT_EQ(error_key([] { parse_experiment_config(kConfig, {"service..trainers=3"}); }), "service..trainers");
  EXPECT_EQ(error_key([&] { parse_experiment_config(kConfig, {"seed.x=1"}); }, &message), "seed.x");
  EXPECT_NE(message.find("scalar"), std::string::npos) << message;
  EXPECT_EQ(error_key([] { parse_experiment_config(kConfig, {"stages=[targetmix]", "stages.5=evaluate"}); }),
            "stages.5");
  EXPECT_EQ(error_key([] { parse_experiment_config(kConfig, {"targetmix.p_tm=[1, "}); }), "targetmix.p_tm");
  // An override that produces a bad value fails on that key.
  EXPECT_EQ(error_key([] { parse_experiment_config(kConfig, {"service.trainers=-2"}); }), "service.trainers");
}

TEST(ExperimentConfig, ProtoRoundTrip) {
  StageRequirement r;
  r.stage = v1::STAGE_ADVMIX;
  r.trainers = 8;
  r.augmenters = 3;
  r.gpus_per_trainer = 1;
  r.steps = 1234;
  const auto back = from_proto(to_proto(r));
  EXPECT_EQ(back.stage, r.stage);
  EXPECT_EQ(back.trainers, r.trainers);
  EXPECT_EQ(back.augmenters, r.augmenters);
  EXPECT_EQ(back.gpus_per_trainer, r.gpus_per_trainer);
  EXPECT_EQ(back.steps, r.steps);
}

}  // namespace
}  // namespace toda::server
