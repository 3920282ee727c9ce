#include "server/artifact_registry.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "server_test_support.h"

namespace toda::server {
namespace {

using testing_support::ScratchDir;

v1::Artifact artifact(v1::Stage stage, int generation, v1::ArtifactKind kind, std::int64_t step,
                      const std::string& uri) {
  v1::Artifact a;
  a.set_stage(stage);
  a.set_generation(generation);
  a.set_kind(kind);
  a.set_step(step);
  a.set_uri(uri);
  return a;
}

TEST(ArtifactRegistry, AttemptDirectoriesAndUris) {
  ScratchDir dir("artifacts");
  ArtifactRegistry registry(dir.path + "/root");
  const auto d = registry.prepare_attempt_dir("exp-1", v1::STAGE_PSEUDO_LABEL, 2);
  EXPECT_TRUE(std::filesystem::is_directory(d));
  EXPECT_EQ(d, registry.root() / "exp-1" / "pseudo_label" / "g2");
  EXPECT_EQ(registry.normalise_uri("exp-1/x.pt"), (registry.root() / "exp-1/x.pt").string());
  EXPECT_EQ(registry.normalise_uri("file:///shared/a/./b.pt"), "/shared/a/b.pt");
  EXPECT_EQ(registry.normalise_uri("/shared/c.pt"), "/shared/c.pt");
  EXPECT_THROW(registry.normalise_uri(""), std::invalid_argument);
  EXPECT_THROW(registry.normalise_uri("s3://bucket/x"), std::invalid_argument);
  EXPECT_THROW(registry.normalise_uri("file://"), std::invalid_argument);
  EXPECT_THROW(registry.normalise_uri("../escape.pt"), std::invalid_argument);
  EXPECT_THROW(registry.normalise_uri(std::string("a\0b", 3)), std::invalid_argument);
}

TEST(ArtifactRegistry, RootMustBeADirectory) {
  ScratchDir dir("artifacts_bad");
  const std::string file = dir.path + "/file";
  std::ofstream(file) << "x";
  EXPECT_THROW(ArtifactRegistry registry(file), std::runtime_error);
  EXPECT_THROW(ArtifactRegistry registry(""), std::runtime_error);
}

TEST(ArtifactRegistry, InputsAreTheEarlierStagesSuccessfulAttemptsAndOwnCheckpoints) {
  const std::vector<v1::Stage> plan = {v1::STAGE_TARGETMIX, v1::STAGE_PSEUDO_LABEL, v1::STAGE_ADVMIX,
                                       v1::STAGE_EVALUATE};
  const std::vector<v1::Artifact> all = {
      artifact(v1::STAGE_TARGETMIX, 0, v1::ARTIFACT_KIND_CHECKPOINT, 50, "/a/tm-g0-50"),  // failed attempt
      artifact(v1::STAGE_TARGETMIX, 1, v1::ARTIFACT_KIND_CHECKPOINT, 100, "/a/tm-g1-100"),
      artifact(v1::STAGE_PSEUDO_LABEL, 0, v1::ARTIFACT_KIND_PSEUDO_LABELS, 0, "/a/pl"),
      artifact(v1::STAGE_ADVMIX, 0, v1::ARTIFACT_KIND_CHECKPOINT, 30, "/a/am-g0-30"),
      artifact(v1::STAGE_ADVMIX, 1, v1::ARTIFACT_KIND_CHECKPOINT, 70, "/a/am-g1-70"),
      artifact(v1::STAGE_ADVMIX, 1, v1::ARTIFACT_KIND_OTHER, 0, "/a/am-g1-log"),
      artifact(v1::STAGE_ADVMIX, 2, v1::ARTIFACT_KIND_CHECKPOINT, 90, "/a/am-g2-90"),  // this attempt's own
  };
  std::int64_t resume = -1;
  const auto inputs = select_stage_inputs(all, plan, {1, 0, -1, -1}, v1::STAGE_ADVMIX, 2, &resume);
  std::vector<std::string> uris;
  for (const auto& a : inputs) uris.push_back(a.uri());
  EXPECT_EQ(uris, (std::vector<std::string>{"/a/tm-g1-100", "/a/pl", "/a/am-g0-30", "/a/am-g1-70"}));
  EXPECT_EQ(resume, 70);

  const auto first = select_stage_inputs(all, plan, {-1, -1, -1, -1}, v1::STAGE_TARGETMIX, 0, &resume);
  EXPECT_TRUE(first.empty());
  EXPECT_EQ(resume, 0);
  EXPECT_THROW(select_stage_inputs(all, plan, {1}, v1::STAGE_ADVMIX, 0, &resume), std::invalid_argument);
}

}  // namespace
}  // namespace toda::server
