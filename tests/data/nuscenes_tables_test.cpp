#include "augment/data/nuscenes_tables.h"

#include <gtest/gtest.h>

#include "tests/data/test_support.h"
#include <unistd.h>

#include <filesystem>
#include <string>

#include "augment/data/dataset.h"

namespace toda::data::nuscenes {
namespace {

// Asserts that parsing `text` as table R fails with a message holding every
// one of `needles`.
template <typename R>
void expect_error(const std::string& text, std::initializer_list<std::string> needles) {
  try {
    parse_table<R>(text, "v1.0-test/" + std::string(table_name<R>()) + ".json");
    ADD_FAILURE() << "no error for: " << text;
  } catch (const DatasetError& e) {
    const std::string msg = e.what();
    for (const auto& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << "'" << n << "' not in: " << msg;
  }
}

template <typename R>
void expect_round_trip(const std::vector<R>& records) {
  const std::string text = serialise_table(records);
  const std::vector<R> back = parse_table<R>(text, "round-trip");
  ASSERT_EQ(back.size(), records.size());
  for (std::size_t i = 0; i < records.size(); ++i) EXPECT_TRUE(back[i] == records[i]) << table_name<R>() << " " << i;
  EXPECT_EQ(serialise_table(back), text);
}

using testing_support::ScratchDir;

// A record laid out as the real v1.0 files are (indentation, key order).
TEST(NuScenesTables, ParsesRealLayout) {
  const std::string text = R"([
{
"token": "70aecbe9b64f4722ab3c230391a3beb8",
"sample_token": "cd21dbfc3bd749c7b10a5c42562e0c42",
"instance_token": "6dd2cbf4c24b4caeb625035869bca7b5",
"visibility_token": "4",
"attribute_tokens": [
"4d8821270b4a47e3a8a300cbec48188e"
],
"translation": [
373.214,
1130.48,
1.25
],
"size": [
0.621,
0.669,
1.642
],
"rotation": [
0.9831098797903927,
0.0,
0.0,
-0.18301629506281616
],
"prev": "a1721876c0944cdd92ebc3c75d55d693",
"next": "1e8e35d365a441a18dd5503a0ee1c208",
"num_lidar_pts": 5,
"num_radar_pts": 0
}
])";
  const auto rows = parse_table<SampleAnnotation>(text, "sample_annotation.json");
  ASSERT_EQ(rows.size(), 1u);
  const SampleAnnotation& a = rows[0];
  EXPECT_EQ(a.token, "70aecbe9b64f4722ab3c230391a3beb8");
  EXPECT_EQ(a.visibility_token, "4");
  EXPECT_EQ(a.attribute_tokens, std::vector<Token>{"4d8821270b4a47e3a8a300cbec48188e"});
  EXPECT_EQ(a.translation, Eigen::Vector3d(373.214, 1130.48, 1.25));
  EXPECT_EQ(a.size, Eigen::Vector3d(0.621, 0.669, 1.642));
  EXPECT_DOUBLE_EQ(a.rotation.w(), 0.9831098797903927);
  EXPECT_DOUBLE_EQ(a.rotation.z(), -0.18301629506281616);
  EXPECT_EQ(a.num_lidar_pts, 5);
  EXPECT_EQ(a.next, "1e8e35d365a441a18dd5503a0ee1c208");
}

TEST(NuScenesTables, EveryTableRoundTrips) {
  expect_round_trip<Attribute>({{"a1", "vehicle.moving", "Vehicle is moving."}, {"a2", "cycle.with_rider", ""}});
  CalibratedSensor lidar{"cs1", "s1", {0.985793, 0.0, 1.84019},
                         Eigen::Quaterniond(0.706749235646644, -0.015300993788500868, 0.01739745181256607,
                                            -0.7070846669051719),
                         std::nullopt};
  CalibratedSensor camera{"cs2", "s2", {1.7, 0.01, 1.51}, Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5), std::nullopt};
  camera.camera_intrinsic = Eigen::Matrix3d();
  *camera.camera_intrinsic << 1266.4, 0, 816.3, 0, 1266.4, 491.5, 0, 0, 1;
  expect_round_trip<CalibratedSensor>({lidar, camera});
  expect_round_trip<Category>({{"c1", "vehicle.car", "Cars.", std::nullopt}, {"c2", "animal", "", 1}});
  expect_round_trip<EgoPose>(
      {{"e1", {411.3039349319818, 1180.8903791765097, 0.0}, Eigen::Quaterniond(0.57, -0.008, 0.011, -0.82).normalized(),
        1531883530440378}});
  expect_round_trip<Instance>({{"i1", "c1", 3, "sa1", "sa3"}});
  expect_round_trip<Log>({{"l1", "n015-2018-07-18-11-07-57+0800", "n015", "2018-07-18", "singapore-onenorth"}});
  expect_round_trip<Map>({{"m1", {"l1", "l2"}, "semantic_prior", "maps/53992ee3023e5494b90c316c183be829.png"},
                          {"m2", {}, "semantic_prior", "maps/x.png"}});
  expect_round_trip<Sample>({{"s1", 1532402927647951, "sc1", "s2", ""}, {"s2", 1532402928147847, "sc1", "", "s1"}});
  SampleAnnotation a;
  a.token = "sa1";
  a.sample_token = "s1";
  a.instance_token = "i1";
  a.attribute_tokens = {"a1", "a2"};
  a.visibility_token = "";
  a.translation = {-1e-300, 1e300, 0.1};
  a.size = {1.9, 4.6, 1.7};
  a.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  a.num_lidar_pts = 0;
  a.num_radar_pts = 12;
  a.next = "sa2";
  expect_round_trip<SampleAnnotation>({a});
  SampleData d{"d1", "s1", "e1", "cs1", "samples/LIDAR_TOP/x.pcd.bin", "pcd", 0, 0, 1532402927647951, true, "d2", ""};
  SampleData c{"d3", "s1", "e3", "cs2", "samples/CAM_FRONT/x.jpg", "jpg", 1600, 900, 1532402927612460, false, "", ""};
  expect_round_trip<SampleData>({d, c});
  expect_round_trip<Scene>({{"sc1", "scene-0061", "Parked truck, construction", "l1", 39, "s1", "s39"}});
  expect_round_trip<Sensor>({{"s1", "LIDAR_TOP", "lidar"}, {"s2", "CAM_FRONT", "camera"}, {"s3", "RADAR_FRONT", "radar"}});
  expect_round_trip<Visibility>({{"1", "v0-40", "low"}, {"4", "v80-100", "high"}});
  expect_round_trip<Sample>({});
}

TEST(NuScenesTables, UnknownKeysAreIgnoredAndCategoryIndexKept) {
  const auto rows = parse_table<Category>(
      R"([{"token": "t", "name": "noise", "description": "", "index": 0, "extra": [1, {"x": 2}]}])", "category.json");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].index, 0);
}

TEST(NuScenesTables, MissingKeyNamesFileRecordTokenAndKey) {
  expect_error<Sample>(R"([{"token": "s0", "timestamp": 1, "scene_token": "x", "next": "", "prev": ""},
                           {"token": "s1", "timestamp": 1, "scene_token": "x", "next": ""}])",
                       {"v1.0-test/sample.json", "record 1", "'s1'", "key 'prev'", "missing"});
  expect_error<Scene>(R"([{"token": "sc"}])", {"scene.json", "record 0", "key 'name'"});
}

TEST(NuScenesTables, MistypedValues) {
  const std::string ego = R"([{"token": "e", "translation": [1, 2, 3], "rotation": [1, 0, 0, 0], "timestamp": TS}])";
  const auto with = [&](const std::string& ts) { return std::string(ego).replace(ego.find("TS"), 2, ts); };
  expect_error<EgoPose>(with("\"15\""), {"record 0", "key 'timestamp'", "expected an integer, got a string"});
  expect_error<EgoPose>(with("1.5"), {"key 'timestamp'", "floating-point"});
  expect_error<EgoPose>(with("18446744073709551615"), {"key 'timestamp'", "out of range"});
  expect_error<EgoPose>(with("null"), {"key 'timestamp'", "null"});
  EXPECT_EQ(parse_table<EgoPose>(with("-7"), "x")[0].timestamp, -7);

  expect_error<EgoPose>(R"([{"token": "e", "translation": [1, 2], "rotation": [1, 0, 0, 0], "timestamp": 0}])",
                        {"key 'translation'", "array of 3 numbers", "array of 2"});
  expect_error<EgoPose>(R"([{"token": "e", "translation": [1, "2", 3], "rotation": [1, 0, 0, 0], "timestamp": 0}])",
                        {"key 'translation'", "element 1"});
  expect_error<EgoPose>(R"([{"token": "e", "translation": [1, 2, 3], "rotation": [2, 0, 0, 0], "timestamp": 0}])",
                        {"key 'rotation'", "unit quaternion"});
  expect_error<EgoPose>(R"([{"token": "e", "translation": [1, 2, 3], "rotation": [0, 0, 0, 0], "timestamp": 0}])",
                        {"key 'rotation'", "unit quaternion"});
  expect_error<EgoPose>(R"([{"token": "", "translation": [1, 2, 3], "rotation": [1, 0, 0, 0], "timestamp": 0}])",
                        {"key 'token'", "empty token"});
  expect_error<EgoPose>(R"([{"token": 5, "translation": [1, 2, 3], "rotation": [1, 0, 0, 0], "timestamp": 0}])",
                        {"key 'token'", "expected a string"});
  expect_error<Instance>(
      R"([{"token": "i", "category_token": "c", "nbr_annotations": -1, "first_annotation_token": "a", "last_annotation_token": "a"}])",
      {"key 'nbr_annotations'", "negative"});
  expect_error<SampleData>(
      R"([{"token": "d", "sample_token": "s", "ego_pose_token": "e", "calibrated_sensor_token": "c", "filename": "f",
           "fileformat": "pcd", "width": 0, "height": 0, "timestamp": 0, "is_key_frame": 1, "next": "", "prev": ""}])",
      {"token 'd'", "key 'is_key_frame'", "expected true or false"});
  expect_error<Map>(R"([{"token": "m", "log_tokens": ["a", ""], "category": "c", "filename": "f"}])",
                    {"key 'log_tokens'", "element 1"});
  expect_error<Sensor>(R"([{"token": "s", "channel": "LIDAR_TOP", "modality": "sonar"}])", {"key 'modality'", "sonar"});
  expect_error<CalibratedSensor>(
      R"([{"token": "c", "sensor_token": "s", "translation": [0, 0, 0], "rotation": [1, 0, 0, 0], "camera_intrinsic": [[1, 0, 0], [0, 1, 0]]}])",
      {"key 'camera_intrinsic'", "3x3"});
}

TEST(NuScenesTables, NegativeSizeAndOverflowingNumber) {
  const std::string base = R"([{"token": "a", "sample_token": "s", "instance_token": "i", "attribute_tokens": [],
    "visibility_token": "", "translation": [0, 0, 0], "size": SIZE, "rotation": [1, 0, 0, 0],
    "num_lidar_pts": 1, "num_radar_pts": 0, "next": "", "prev": ""}])";
  const auto with = [&](const std::string& size) { return std::string(base).replace(base.find("SIZE"), 4, size); };
  EXPECT_NO_THROW(parse_table<SampleAnnotation>(with("[1, 2, 3]"), "x"));
  expect_error<SampleAnnotation>(with("[1, -2, 3]"), {"key 'size'", "element 1 is negative"});
  expect_error<SampleAnnotation>(with("[1, 1e400, 3]"), {"sample_annotation.json", "invalid JSON"});
}

TEST(NuScenesTables, StructuralErrors) {
  expect_error<Sample>("", {"v1.0-test/sample.json", "invalid JSON"});
  expect_error<Sample>(R"({"token": "s"})", {"expected a JSON array of sample records, got an object"});
  expect_error<Sample>("42", {"expected a JSON array", "an integer"});
  expect_error<Sample>(R"([{"token": "s0", "timestamp": 1, "scene_token": "x", "next": "", "prev": ""}, 7])",
                       {"record 1", "expected an object, got an integer"});
  expect_error<Sample>(R"([[1]])", {"record 0", "expected an object, got an array"});
  expect_error<Sample>(R"([{"token": "s0", "timestamp": 1, "scene_token": "x", "next": "", "prev": ""}, {"tok)",
                       {"invalid JSON after 1 complete records"});
  expect_error<Sample>(R"([] [])", {"invalid JSON"});
  expect_error<Sample>(R"([{"token": "s", "deep": [[[[[1]]]]]}])", {"record 0", "nested deeper"});
  EXPECT_TRUE(parse_table<Sample>("[]", "x").empty());
  EXPECT_TRUE(parse_table<Sample>(" \n[ ]\n", "x").empty());
}

TEST(NuScenesTables, SerialiseRejectsNonFinite) {
  EgoPose e;
  e.token = "bad";
  e.translation.x() = std::nan("");
  try {
    serialise_table<EgoPose>({EgoPose{}, e});
    FAIL() << "no error";
  } catch (const DatasetError& err) {
    const std::string msg = err.what();
    EXPECT_NE(msg.find("ego_pose.json: record 1 (token 'bad'): key 'translation'"), std::string::npos) << msg;
  }
}

TEST(NuScenesTables, FilesRoundTripAndMissingFileIsNamed) {
  const ScratchDir scratch("nuscenes_tables");
  const std::string& dir = scratch.path;
  const std::string path = dir + "/v1.0-x/log.json";
  const std::vector<Log> logs = {{"l", "f", "v", "2020-01-01", "boston-seaport"}};
  write_table_file(path, logs);
  EXPECT_TRUE(read_table_file<Log>(path)[0] == logs[0]);
  try {
    read_table_file<Log>(dir + "/missing.json");
    FAIL() << "no error";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("missing.json"), std::string::npos);
  }
}

// A table over the size limit is refused before it is read (sparse: no disk used).
TEST(NuScenesTables, ATableOverTheSizeLimitIsRefusedUnread) {
  const ScratchDir scratch("nuscenes_table_limit");
  const std::string path = scratch.path + "/sample_data.json";
  write_table_file<SampleData>(path, {});
  std::filesystem::resize_file(path, kMaxTableBytes + 1);
  try {
    read_table_file<SampleData>(path);
    FAIL() << "read a table over the limit";
  } catch (const DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("sample_data.json: " + std::to_string(kMaxTableBytes + 1) +
                                         " bytes, more than the " + std::to_string(kMaxTableBytes)),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace toda::data::nuscenes
