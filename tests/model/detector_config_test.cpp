// DetectorConfig: the shipped configs load with the values the paper and
// OpenPCDet give; malformed files, unknown keys and bad values fail with a
// message that names the file and the key.
#include "model/detector_config.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace toda::model {
namespace {

std::string config_path(const std::string& name) {
  return std::string(TODA_SOURCE_DIR) + "/configs/models/" + name + ".yaml";
}

// A complete, valid config in YAML: the tiny one.
const char* kValid = R"(
name: t
point_cloud_range: [-8, -8, -2, 8, 8, 2]
encoder: {pillar_size: [0.5, 0.5], filters: [16, 16]}
backbone:
  layer_nums: [1, 1]
  layer_strides: [2, 2]
  num_filters: [16, 32]
  upsample_strides: [1, 2]
  num_upsample_filters: [16, 16]
head: {tasks: [[car]], shared_conv_channels: 16, head_conv_channels: 16}
targets: {out_size_factor: 2}
loss: {code_weights: [1, 1, 1, 1, 1, 1, 0.2, 0.2]}
)";

// The error message of parsing `text`, or "" when it parses.
std::string error_of(const std::string& text) {
  try {
    parse_detector_config_text(text, "cfg.yaml");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

TEST(DetectorConfig, NuScenesConfigIsTheOpenPcdetPillarCenterPoint) {
  const DetectorConfig c = load_detector_config(config_path("centerpoint_pillar_nuscenes"));
  EXPECT_EQ(c.name, "centerpoint_pillar_nuscenes");
  EXPECT_EQ(c.grid_size(), (std::array<int, 2>{512, 512}));
  EXPECT_EQ(c.out_grid_size(), (std::array<int, 2>{128, 128}));
  EXPECT_EQ(c.point_cloud_range, (PointCloudRange{-51.2f, -51.2f, -5.f, 51.2f, 51.2f, 3.f}));
  EXPECT_EQ(c.encoder.filters, (std::vector<int>{64, 64}));
  EXPECT_EQ(c.backbone.layer_nums, (std::vector<int>{3, 5, 5}));
  EXPECT_EQ(c.backbone.upsample_strides, (std::vector<double>{0.5, 1, 2}));
  EXPECT_EQ(c.backbone.bn_eps, 1e-3);
  EXPECT_EQ(c.class_names(), (std::vector<std::string>{"car"}));
  EXPECT_FALSE(c.head.with_velocity);
  EXPECT_EQ(c.regression_channels(), 8);
  EXPECT_EQ(c.loss.code_weights, (std::vector<double>{1, 1, 1, 1, 1, 1, 0.2, 0.2}));
  EXPECT_EQ(c.loss.loc_weight, 0.25);
  EXPECT_EQ(c.targets.out_size_factor, 4);
  EXPECT_EQ(c.targets.min_radius, 2);
  EXPECT_EQ(c.targets.max_objects, 500);
  EXPECT_EQ(c.post_process.max_post_nms, 83);
  EXPECT_EQ(c.post_process.nms_iou_threshold, 0.2);
  EXPECT_EQ(c.optimizer.moms, (std::array<double, 2>{0.95, 0.85}));
  EXPECT_EQ(c.optimizer.grad_norm_clip, 10);
}

TEST(DetectorConfig, WaymoAndTinyConfigsLoad) {
  const DetectorConfig w = load_detector_config(config_path("centerpoint_pillar_waymo"));
  EXPECT_EQ(w.grid_size(), (std::array<int, 2>{468, 468}));
  EXPECT_EQ(w.out_grid_size(), (std::array<int, 2>{468, 468}));
  const DetectorConfig t = load_detector_config(config_path("centerpoint_pillar_tiny"));
  EXPECT_EQ(t.grid_size(), (std::array<int, 2>{128, 128}));
  EXPECT_EQ(t.out_grid_size(), (std::array<int, 2>{64, 64}));
}

TEST(DetectorConfig, DefaultsFillOptionalSections) {
  const DetectorConfig c = parse_detector_config_text(kValid, "cfg.yaml");
  EXPECT_EQ(c.grid_size(), (std::array<int, 2>{32, 32}));
  EXPECT_EQ(c.out_grid_size(), (std::array<int, 2>{16, 16}));
  EXPECT_TRUE(c.encoder.use_absolute_xyz);
  EXPECT_EQ(c.head.num_head_convs, 2);
  EXPECT_EQ(c.head.heatmap_init_bias, -2.19);
  EXPECT_EQ(c.post_process.score_threshold, 0.1);
  EXPECT_EQ(c.optimizer.pct_start, 0.4);
}

TEST(DetectorConfig, ClassNamesListEveryTaskInOrder) {
  const DetectorConfig c =
      parse_detector_config_text(replaced(kValid, "tasks: [[car]]", "tasks: [[car], [truck, bus]]"), "cfg.yaml");
  EXPECT_EQ(c.class_names(), (std::vector<std::string>{"car", "truck", "bus"}));
}

TEST(DetectorConfig, SyntaxErrorsAndMissingFilesNameTheFile) {
  EXPECT_NE(error_of("name: [unclosed").find("cfg.yaml"), std::string::npos);
  try {
    load_detector_config("/nonexistent/model.yaml");
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model.yaml"), std::string::npos) << e.what();
  }
  EXPECT_NE(error_of("just a string").find("expected a map"), std::string::npos);
}

TEST(DetectorConfig, UnknownAndMissingKeysAreNamed) {
  const std::string unknown = error_of(replaced(kValid, "filters: [16, 16]", "filters: [16, 16], filterz: 3"));
  EXPECT_NE(unknown.find("cfg.yaml"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("'encoder.filterz': unknown key"), std::string::npos) << unknown;
  const std::string top = error_of(std::string(kValid) + "trainer: {}\n");
  EXPECT_NE(top.find("'trainer': unknown key"), std::string::npos) << top;
  const std::string missing = error_of(replaced(kValid, "name: t\n", ""));
  EXPECT_NE(missing.find("'name': missing"), std::string::npos) << missing;
}

struct BadValue {
  const char* from;
  const char* to;
  const char* key;  // what the message must name
};

TEST(DetectorConfig, BadValuesAreRejectedNamingTheKey) {
  const BadValue cases[] = {
      {"pillar_size: [0.5, 0.5]", "pillar_size: [-0.5, 0.5]", "'encoder.pillar_size'"},
      {"pillar_size: [0.5, 0.5]", "pillar_size: [0.3, 0.5]", "'encoder.pillar_size'"},  // 16 / 0.3 pillars
      {"pillar_size: [0.5, 0.5]", "pillar_size: [0.5]", "'encoder.pillar_size'"},
      {"filters: [16, 16]", "filters: [15, 16]", "'encoder.filters[0]'"},
      {"filters: [16, 16]", "filters: [16, abc]", "'encoder.filters"},
      {"filters: [16, 16]", "filters: [16, 1.5]", "'encoder.filters'"},
      {"filters: [16, 16]}", "filters: [16, 16], use_absolute_xyz: maybe}", "'encoder.use_absolute_xyz'"},
      {"point_cloud_range: [-8, -8, -2, 8, 8, 2]", "point_cloud_range: [8, -8, -2, -8, 8, 2]", "'point_cloud_range'"},
      {"layer_strides: [2, 2]", "layer_strides: [2, 2, 2]", "'backbone.layer_strides'"},
      {"upsample_strides: [1, 2]", "upsample_strides: [1, 4]", "'backbone.upsample_strides'"},
      {"upsample_strides: [1, 2]", "upsample_strides: [1, 1.5]", "'backbone.upsample_strides'"},
      {"out_size_factor: 2", "out_size_factor: 4", "'targets.out_size_factor'"},
      {"tasks: [[car]]", "tasks: [[spaceship]]", "'head.tasks'"},
      {"tasks: [[car]]", "tasks: [[car], [car]]", "'head.tasks'"},
      {"tasks: [[car]]", "tasks: []", "'head.tasks'"},
      {"tasks: [[car]]", "tasks: car", "'head.tasks'"},
      {"code_weights: [1, 1, 1, 1, 1, 1, 0.2, 0.2]", "code_weights: [1, 1]", "'loss.code_weights'"},
      {"head_conv_channels: 16}", "head_conv_channels: 16, with_velocity: true}", "'loss.code_weights'"},
      {"head_conv_channels: 16}", "head_conv_channels: 0}", "'head.head_conv_channels'"},
      {"out_size_factor: 2}", "out_size_factor: 2, gaussian_overlap: 1.5}", "'targets.gaussian_overlap'"},
      {"encoder: {", "optimizer: {lr: -1}\nencoder: {", "'optimizer.lr'"},
      {"encoder: {", "optimizer: {moms: [0.95, 1.2]}\nencoder: {", "'optimizer.moms'"},
      {"encoder: {", "post_process: {score_threshold: 2}\nencoder: {", "'post_process.score_threshold'"},
      {"encoder: {", "post_process: {nms_iou_threshold: .nan}\nencoder: {", "'post_process.nms_iou_threshold'"},
  };
  for (const BadValue& c : cases) {
    const std::string message = error_of(replaced(kValid, c.from, c.to));
    EXPECT_NE(message.find("cfg.yaml"), std::string::npos) << c.to << " -> " << message;
    EXPECT_NE(message.find(c.key), std::string::npos) << c.to << " -> " << message;
  }
}

TEST(DetectorConfig, BackboneOutputSizeFollowsEveryLevel) {
  BevBackboneConfig b;  // OpenPCDet nuScenes: strides 2, 2, 2; upsample 0.5, 1, 2
  EXPECT_EQ(backbone_output_size(b, {512, 512}, "x"), (std::array<int, 2>{128, 128}));
  EXPECT_EQ(backbone_output_size(b, {512, 256}, "x"), (std::array<int, 2>{128, 64}));
  EXPECT_THROW(backbone_output_size(b, {470, 470}, "x"), std::invalid_argument);
  b.layer_strides = {1, 2, 2};
  b.upsample_strides = {1, 2, 4};
  EXPECT_EQ(backbone_output_size(b, {468, 468}, "x"), (std::array<int, 2>{468, 468}));
  EXPECT_THROW(backbone_output_size(b, {470, 470}, "x"), std::invalid_argument);
}

TEST(DetectorConfig, ValidateCatchesConfigsBuiltInCode) {
  DetectorConfig c;  // the header's defaults: the nuScenes-like detector, unnamed
  EXPECT_THROW(validate_detector_config(c, "code"), std::invalid_argument);
  c.name = "x";
  EXPECT_NO_THROW(validate_detector_config(c, "code"));
  c.encoder.filters.clear();
  EXPECT_THROW(validate_detector_config(c, "code"), std::invalid_argument);
}

}  // namespace
}  // namespace toda::model
