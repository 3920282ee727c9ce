#include "model/eval/nuscenes_eval_boxes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_results.h"
#include "tests/data/test_support.h"

namespace toda::eval::nuscenes {
namespace {

using data::testing_support::contains;
using data::testing_support::error_of;
using data::testing_support::ScratchDir;

const char* kOneBox = R"({"results": {"tok": [{"sample_token": "tok", "translation": [1, 2, 3],
  "size": [2.0, 4.0, 1.5], "rotation": [1, 0, 0, 0], "velocity": [0.5, -0.5],
  "detection_name": "car", "detection_score": 0.25, "attribute_name": "vehicle.moving"}]}})";

std::string with(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

TEST(NuScenesEvalBoxes, ParsesTheDevkitLayoutWithItsDefaults) {
  const EvalBoxes b = parse_eval_boxes(kOneBox, "p.json");
  ASSERT_EQ(b.num_samples(), 1u);
  const EvalBox& x = b.boxes(0)[0];
  EXPECT_EQ(x.translation, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(x.size, Eigen::Vector3d(2, 4, 1.5));
  EXPECT_EQ(x.velocity, Eigen::Vector2d(0.5, -0.5));
  EXPECT_FALSE(x.ego_translation.has_value());
  EXPECT_EQ(x.num_pts, -1);
  EXPECT_EQ(x.detection_score, 0.25);
  EXPECT_TRUE(b.meta.is_null());
  // Ground truth as DetectionBox.serialize() writes it: no score is -1.
  const EvalBoxes g = parse_eval_boxes(with(kOneBox, "\"detection_score\": 0.25, ", ""), "g.json");
  EXPECT_EQ(g.boxes(0)[0].detection_score, -1);
}

TEST(NuScenesEvalBoxes, KeepsSampleOrderAndRoundTrips) {
  EvalBoxes b;
  b.meta = {{"use_lidar", true}, {"use_camera", false}};
  for (const std::string token : {"zeta", "alpha", "mid"}) {
    std::vector<EvalBox> list;
    for (int i = 0; i < 2; ++i) {
      EvalBox x;
      x.sample_token = token;
      x.translation = {0.1 * i, 1.0 / 3, -2};
      x.velocity = {std::nan(""), 1e-9};
      x.ego_translation = Eigen::Vector3d(1, 2, 3);
      x.num_pts = 7 * i;
      x.detection_name = i ? "pedestrian" : "car";
      x.detection_score = i ? 1.0 : 0.3;
      list.push_back(x);
    }
    b.add_boxes(token, list);
  }
  b.add_boxes("empty", {});
  const std::string text = serialise_eval_boxes(b);
  EXPECT_TRUE(contains(text, "NaN"));                       // as Python's json module writes it
  EXPECT_TRUE(contains(text, "\"detection_score\": 1.0"));  // always a float
  const EvalBoxes back = parse_eval_boxes(text, "x");
  EXPECT_EQ(back, b);
  EXPECT_EQ(back.sample_tokens(), (std::vector<std::string>{"zeta", "alpha", "mid", "empty"}));
  EXPECT_EQ(back.meta, b.meta);
  EXPECT_TRUE(std::isnan(back.boxes(0)[0].velocity.x()));
  ScratchDir dir("eval_boxes");
  write_eval_boxes(dir.path + "/b.json", b);
  EXPECT_EQ(read_eval_boxes(dir.path + "/b.json"), b);
}

TEST(NuScenesEvalBoxes, ReadsWhatTheDataLayerWrites) {
  data::nuscenes::Results r;
  data::nuscenes::Detection d;
  d.sample_token = "s1";
  d.box.translation = {10, 20, 1};
  d.box.size = {2, 4, 1.5};
  d.box.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()));
  d.velocity = {1, 2};
  d.detection_name = "car";
  d.detection_score = 0.75;
  d.attribute_name = "vehicle.moving";
  d.ego_translation = Eigen::Vector3d(9, 19, 1);
  d.num_pts = 12;
  r.detections["s1"] = {d};
  r.detections["s0"] = {};
  const std::string text = data::nuscenes::serialise_results(r);
  EXPECT_EQ(data::nuscenes::parse_results(text, "r.json"), r);  // the optional keys round-trip there too
  const EvalBoxes parsed = parse_eval_boxes(text, "r.json");
  const EvalBoxes direct = eval_boxes_from_results(r, "r.json");
  EXPECT_EQ(parsed, direct);
  EXPECT_EQ(parsed.meta, direct.meta);
  EXPECT_EQ(direct.sample_tokens(), (std::vector<std::string>{"s0", "s1"}));
  const EvalBox& b = direct.boxes(1)[0];
  EXPECT_EQ(*b.ego_translation, Eigen::Vector3d(9, 19, 1));
  EXPECT_EQ(b.num_pts, 12);
  EXPECT_NEAR(b.rotation[0], std::cos(0.25), 1e-15);
  d.num_pts.reset();
  r.detections["s1"] = {d};
  EXPECT_EQ(eval_boxes_from_results(r, "r.json").boxes(1)[0].num_pts, -1);
}

TEST(NuScenesEvalBoxes, NullOrNanVelocityIsUnknown) {
  const EvalBoxes a = parse_eval_boxes(with(kOneBox, "[0.5, -0.5]", "[null, NaN]"), "p.json");
  EXPECT_TRUE(a.boxes(0)[0].velocity.array().isNaN().all());
  // A "NaN" inside a string stays text.
  const EvalBoxes s = parse_eval_boxes(with(with(kOneBox, "\"tok\": [", "\"NaN\\\"x\": ["), "\"sample_token\": \"tok\"",
                                            "\"sample_token\": \"NaN\\\"x\""),
                                       "p.json");
  EXPECT_EQ(s.sample_tokens()[0], "NaN\"x");
  // Escapes are decoded.
  const EvalBoxes e = parse_eval_boxes(with(with(kOneBox, "\"tok\": [", "\"t\\u00e9\\n\": ["),
                                            "\"sample_token\": \"tok\"", "\"sample_token\": \"t\xc3\xa9\\n\""),
                                       "p.json");
  EXPECT_EQ(e.sample_tokens()[0], "t\xc3\xa9\n");
  // Unknown keys are ignored, nested or not.
  const EvalBoxes u =
      parse_eval_boxes(with(kOneBox, "\"size\"", "\"extra\": {\"a\": [1, {\"b\": null}]}, \"size\""), "p.json");
  EXPECT_EQ(u.boxes(0).size(), 1u);
}

TEST(NuScenesEvalBoxes, BadFilesAreRejectedWithTheirPlace) {
  const auto err = [](const std::string& text) { return error_of([&] { parse_eval_boxes(text, "p.json"); }); };
  const auto expect = [&](const std::string& text, std::initializer_list<std::string> needles) {
    const std::string e = err(text);
    for (const auto& n : needles) EXPECT_TRUE(contains(e, n)) << e << "\n  lacks: " << n;
  };
  expect("{\"results\": ", {"p.json: key 'results'", "the end of the file"});
  expect("{\"results\": {\"a\" []}}", {"p.json: invalid JSON at line 1, column 18", "expected ':'"});
  expect("{\"results\": {}}\n\n x", {"line 3, column 2", "after the top-level object"});
  expect("{\"results\": {\"a\\u12\": []}}", {"\\u escape"});
  expect(with(kOneBox, "0.25", "0."), {"invalid JSON at line 3", "decimal point"});
  expect("[]", {"top level", "an object"});
  expect("{\"meta\": {}}", {"'results': missing"});
  expect("{\"results\": []}", {"'results'", "an object"});
  expect("{\"results\": {\"a\": {}}}", {"results['a']", "an array of boxes"});
  expect("{\"results\": {\"a\": [], \"a\": []}}", {"'a' appears twice"});
  expect("{\"results\": {}, \"results\": {}}", {"'results' appears twice"});
  expect("{\"results\": {\"a\": [3]}}", {"results['a'][0]", "expected an object"});
  expect(with(kOneBox, "\"size\": [2.0, 4.0, 1.5], ", ""), {"results['tok'][0]", "'size': missing"});
  expect(with(kOneBox, "[2.0, 4.0, 1.5]", "[2.0, 4.0]"), {"'size'", "an array of 2"});
  expect(with(kOneBox, "[2.0, 4.0, 1.5]", "[2.0, 0, 1.5]"), {"'size'", "positive"});
  expect(with(kOneBox, "[1, 2, 3]", "[1, \"2\", 3]"), {"'translation'", "a string"});
  expect(with(kOneBox, "[1, 2, 3]", "[1, NaN, 3]"), {"'translation'", "NaN is allowed only in velocity"});
  expect(with(kOneBox, "[1, 2, 3]", "[1, null, 3]"), {"'translation'", "an array holding null"});
  expect(with(kOneBox, "[1, 2, 3]", "[1, Infinity, 3]"), {"'translation'", "not finite"});
  expect(with(kOneBox, "[1, 0, 0, 0]", "[0, 0, 0, 0]"), {"'rotation'", "non-zero"});
  expect(with(kOneBox, "\"car\"", "\"tram\""), {"'detection_name'", "'tram'"});
  expect(with(kOneBox, "\"vehicle.moving\"", "\"vehicle.flying\""), {"'attribute_name'"});
  expect(with(kOneBox, "0.25", "\"high\""), {"'detection_score'", "a string"});
  expect(with(kOneBox, "\"sample_token\": \"tok\"", "\"sample_token\": \"other\""), {"differs"});
  expect(with(kOneBox, "\"attribute_name\"", "\"num_pts\": 2.5, \"attribute_name\""), {"'num_pts'", "an integer"});
  expect(with(kOneBox, "\"attribute_name\"", "\"num_pts\": -4, \"attribute_name\""), {"'num_pts'"});
  expect(with(kOneBox, "\"attribute_name\"", "\"ego_translation\": [1, 2], \"attribute_name\""), {"'ego_translation'"});
  expect(with(kOneBox, "\"attribute_name\"", "\"size\": [1, 1, 1], \"attribute_name\""), {"'size': appears twice"});
  expect(with(kOneBox, "[0.5, -0.5]", "[1e999, 0]"), {"'velocity'", "infinite"});  // Python: float('1e999') is inf
  EvalBox inf;
  inf.velocity.x() = INFINITY;
  EXPECT_TRUE(contains(error_of([&] { check_eval_box(inf, "here"); }), "here: key 'velocity': infinite"));
  EXPECT_TRUE(contains(error_of([] { read_eval_boxes("/nonexistent/p.json"); }), "/nonexistent/p.json"));
}

}  // namespace
}  // namespace toda::eval::nuscenes
