// The pseudo-label artifact: round trip, atomic finish, and corruption.
#include "augment/pseudo_label_artifact.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "../data/test_support.h"

namespace toda::augment {
namespace {

using toda::data::Box3D;
using toda::data::Frame;
using toda::data::testing_support::contains;
using toda::data::testing_support::error_of;
using toda::data::testing_support::ScratchDir;

Frame scan(const std::string& id, int n, float offset) {
  Frame f;
  f.frame_id = id;
  f.points.xyzi.resize(n, 4);
  for (int i = 0; i < n; ++i) f.points.xyzi.row(i) << offset + i, 0.5f * i, 1.f, 0.1f;
  Box3D b;
  b.center = {1, 2, 1};
  b.size = {4, 2, 1.5};
  b.heading = 0.25;
  b.score = 0.7f;
  f.boxes = {b};
  return f;
}

PointGradient gradient_of(int n, float scale) {
  PointGradient g(n, 3);
  for (int i = 0; i < n; ++i) g.row(i) << scale * i, -scale, 0.5f;
  return g;
}

// A finished artifact at `path` holding the one frame `f` with `gradient`.
void write_one_frame(const std::string& path, const Frame& f, const PointGradient& gradient) {
  PseudoLabelArtifactWriter w(path, "{}");
  w.add(f.frame_id, f.points, f.boxes, gradient);
  w.finish();
}

TEST(PseudoLabelArtifact, RoundTrip) {
  ScratchDir dir("pl_artifact");
  const std::string path = dir.path + "/exp/pseudo_labels.todapl";
  const Frame a = scan("a", 10, 0), b = scan("b", 0, 0);
  {
    PseudoLabelArtifactWriter w(path, R"({"experiment": "e1", "teacher": "ckpt-3"})");
    w.add(a.frame_id, a.points, a.boxes, gradient_of(10, 0.25f));
    w.add(b.frame_id, b.points, {}, gradient_of(0, 1));
    EXPECT_FALSE(std::filesystem::exists(path));  // not before finish()
    w.finish();
  }
  PseudoLabelArtifactReader r(path);
  EXPECT_EQ(r.frame_ids(), (std::vector<std::string>{"a", "b"}));
  EXPECT_TRUE(contains(r.header_json(), "\"teacher\":\"ckpt-3\""));
  const PseudoLabelRecord ra = r.read_for(a);
  ASSERT_EQ(ra.boxes.size(), 1u);
  EXPECT_EQ(ra.boxes[0].center, a.boxes[0].center);
  EXPECT_DOUBLE_EQ(ra.boxes[0].heading, 0.25);
  EXPECT_FLOAT_EQ(ra.boxes[0].score, 0.7f);
  EXPECT_TRUE(ra.gradient.isApprox(gradient_of(10, 0.25f), 0.f));
  EXPECT_EQ(r.read("b").gradient.rows(), 0);
}

TEST(PseudoLabelArtifact, UnfinishedWriterLeavesNothing) {
  ScratchDir dir("pl_unfinished");
  const std::string path = dir.path + "/p.todapl";
  {
    PseudoLabelArtifactWriter w(path, "{}");
    const Frame a = scan("a", 3, 0);
    w.add("a", a.points, {}, gradient_of(3, 1));
  }
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_TRUE(std::filesystem::is_empty(dir.path)) << "the partial file must be removed";
}

TEST(PseudoLabelArtifact, TwoWritersOfOnePathNeverShareAFile) {
  ScratchDir dir("pl_two_writers");
  const std::string path = dir.path + "/p.todapl";
  const Frame a = scan("a", 4, 0), b = scan("b", 6, 2);
  {
    PseudoLabelArtifactWriter first(path, R"({"pass": 1})");
    PseudoLabelArtifactWriter second(path, R"({"pass": 2})");
    first.add("a", a.points, a.boxes, gradient_of(4, 1));
    second.add("b", b.points, {}, gradient_of(6, 2));
    first.finish();
    PseudoLabelArtifactReader after_first(path);
    EXPECT_EQ(after_first.frame_ids(), (std::vector<std::string>{"a"}));
    second.finish();
  }
  PseudoLabelArtifactReader r(path);  // the last finish wins, whole
  EXPECT_TRUE(contains(r.header_json(), "\"pass\":2"));
  EXPECT_EQ(r.frame_ids(), (std::vector<std::string>{"b"}));
  EXPECT_TRUE(r.read_for(b).gradient.isApprox(gradient_of(6, 2), 0.f));
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path)) ++files;
  EXPECT_EQ(files, 1u) << "no partial file may be left";
}

TEST(PseudoLabelArtifact, AnAbandonedPassKeepsTheEarlierArtifact) {
  ScratchDir dir("pl_abandoned");
  const std::string path = dir.path + "/p.todapl";
  const Frame a = scan("a", 5, 0);
  write_one_frame(path, a, gradient_of(5, 1));
  {
    PseudoLabelArtifactWriter w(path, "{}");  // a second pass that dies before finish()
    w.add("b", a.points, {}, gradient_of(5, 3));
  }
  PseudoLabelArtifactReader r(path);
  EXPECT_EQ(r.frame_ids(), (std::vector<std::string>{"a"}));
  EXPECT_TRUE(r.read_for(a).gradient.isApprox(gradient_of(5, 1), 0.f));
}

TEST(PseudoLabelArtifact, WriterValidates) {
  ScratchDir dir("pl_validate");
  PseudoLabelArtifactWriter w(dir.path + "/p.todapl", "{}");
  const Frame a = scan("a", 4, 0);
  EXPECT_THROW(w.add("a", a.points, {}, gradient_of(3, 1)), std::invalid_argument);
  PointGradient nan = gradient_of(4, 1);
  nan(1, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(w.add("a", a.points, {}, nan), std::invalid_argument);
  w.add("a", a.points, {}, gradient_of(4, 1));
  EXPECT_THROW(w.add("a", a.points, {}, gradient_of(4, 1)), std::invalid_argument);
  EXPECT_THROW(PseudoLabelArtifactWriter(dir.path + "/q.todapl", "[1]"), std::invalid_argument);
}

TEST(PseudoLabelArtifact, DetectsCorruptionTruncationAndChangedScans) {
  ScratchDir dir("pl_corrupt");
  const std::string path = dir.path + "/p.todapl";
  const Frame a = scan("a", 20, 0);
  write_one_frame(path, a, gradient_of(20, 1));
  PseudoLabelArtifactReader ok(path);
  EXPECT_TRUE(contains(error_of([&] { ok.read("zz"); }), "no pseudo-labels for frame 'zz'"));
  EXPECT_TRUE(contains(error_of([&] { ok.read_for(scan("a", 20, 1.f)); }), "differs from the one"));

  // Flip one byte of the gradient: CRC mismatch.
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x40;
  const std::string bad = dir.path + "/bad.todapl";
  std::ofstream(bad, std::ios::binary) << flipped;
  EXPECT_TRUE(contains(error_of([&] { PseudoLabelArtifactReader(bad).read("a"); }), "CRC mismatch"));

  // Truncated: the footer is gone.
  std::ofstream(bad, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() - 5);
  EXPECT_TRUE(contains(error_of([&] { PseudoLabelArtifactReader{bad}; }), "truncated or was never finished"));
  std::ofstream(bad, std::ios::binary | std::ios::trunc) << "TODAPL0";
  EXPECT_TRUE(contains(error_of([&] { PseudoLabelArtifactReader{bad}; }), "too short"));
  EXPECT_TRUE(contains(error_of([&] { PseudoLabelArtifactReader{dir.path + "/missing"}; }), "cannot open"));
}

}  // namespace
}  // namespace toda::augment
