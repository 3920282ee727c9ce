// Determinism of the augmentation pipeline: the same (pipeline, seed, epoch,
// index) gives the same canonical bytes in-process whatever the call order
// or thread count, and in separate `toda augment` processes; another seed,
// epoch or index gives other bytes. Also the canonical codec itself.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "augment/augment_pipeline.h"
#include "augment/data/dataset.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"
#include "augment/pipeline_sample_codec.h"
#include "mix_test_scenes.h"

namespace toda::augment {
namespace {

namespace fs = std::filesystem;
using toda::data::DatasetError;

const std::string kRoot = TODA_SOURCE_DIR;
const std::string kBenchmark = kRoot + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml";

// The synthetic frames `toda augment --synthetic` reads for a sample index.
struct SyntheticFrames {
  SyntheticFrames() : config(toda::data::synth::load_synth_config(kBenchmark)) {}
  SampleInputs inputs(std::uint64_t index) const {
    const auto n_s = static_cast<std::uint64_t>(config.source.frames("train"));
    const auto n_t = static_cast<std::uint64_t>(config.target.frames("train"));
    SampleInputs in;
    in.primary = make_sample(toda::data::synth::generate_frame(config.source, "train", static_cast<std::int64_t>(index % n_s)),
                             Origin::kSource);
    in.partner = make_sample(toda::data::synth::generate_frame(config.target, "train", static_cast<std::int64_t>(index % n_t)),
                             Origin::kTarget);
    return in;
  }
  toda::data::synth::SynthConfig config;
};

const SyntheticFrames& synthetic() {
  static const SyntheticFrames frames;
  return frames;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// ------------------------------------------------------------------ codec

Sample rich_sample() {
  Sample s = make_sample(testing::street_frame(4, 500, 4, 20, 0.5f, "rich"), Origin::kSource, FrameLabels::kPseudo);
  s.frame.sequence_id = "seq-1";
  s.frame.timestamp_us = -123456789;
  s.frame.pose.translate(Eigen::Vector3d(1.5, -2, 0.25));
  s.frame.points.time.assign(static_cast<std::size_t>(s.frame.points.size()), 0.0125f);
  s.point_origin[3] = Origin::kAdded;
  s.box_origin[1] = Origin::kPasted;
  s.frame.boxes[0].velocity = Eigen::Vector2d(3.5, -0.25);
  s.frame.boxes[0].score = 0.42f;
  s.frame.boxes[2].cls = toda::data::ObjectClass::kCyclist;
  s.frame.boxes[2].label = "cyclist";
  s.frame.boxes[2].id = "track-9";
  return s;
}

TEST(SampleCodec, RoundTripsEveryField) {
  const Sample s = rich_sample();
  const std::string bytes = encode_sample(s);
  const Sample d = decode_sample(bytes);
  EXPECT_EQ(encode_sample(d), bytes);
  EXPECT_EQ(d.frame.frame_id, "rich");
  EXPECT_EQ(d.frame.sequence_id, "seq-1");
  EXPECT_EQ(d.frame.timestamp_us, -123456789);
  EXPECT_TRUE(d.frame.pose.matrix() == s.frame.pose.matrix());
  EXPECT_EQ(d.frame.dataset, s.frame.dataset);
  EXPECT_EQ(d.labels, FrameLabels::kPseudo);
  EXPECT_TRUE(d.frame.points.xyzi == s.frame.points.xyzi);
  EXPECT_EQ(d.frame.points.ring, s.frame.points.ring);
  EXPECT_EQ(d.frame.points.time, s.frame.points.time);
  EXPECT_EQ(d.point_origin, s.point_origin);
  EXPECT_EQ(d.box_origin, s.box_origin);
  ASSERT_EQ(d.frame.boxes.size(), s.frame.boxes.size());
  EXPECT_TRUE(*d.frame.boxes[0].velocity == *s.frame.boxes[0].velocity);
  EXPECT_FALSE(d.frame.boxes[1].velocity);
  EXPECT_EQ(d.frame.boxes[0].score, 0.42f);
  EXPECT_EQ(d.frame.boxes[2].cls, toda::data::ObjectClass::kCyclist);
  EXPECT_EQ(d.frame.boxes[2].id, "track-9");
  EXPECT_EQ(d.frame.boxes[3].num_points, s.frame.boxes[3].num_points);
  // Hand-checked layout: magic, version 1, then the header bytes.
  EXPECT_EQ(bytes.substr(0, 8), "TODASMPL");
  EXPECT_EQ(bytes.substr(8, 4), std::string("\x01\x00\x00\x00", 4));
  EXPECT_EQ(bytes[12], 1);  // nuscenes
  EXPECT_EQ(bytes[13], 1);  // pseudo
  EXPECT_EQ(bytes[14], 3);  // ring and time
}

TEST(SampleCodec, RejectsDamagedBytesWithTheOffset) {
  const std::string bytes = encode_sample(rich_sample());
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  auto message = [](const std::string& b) {
    try {
      decode_sample(b, "damaged.bin");
    } catch (const DatasetError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(flipped).find("damaged.bin: CRC mismatch"), std::string::npos);
  EXPECT_NE(message(bytes.substr(0, 30)).find("damaged.bin"), std::string::npos);
  EXPECT_NE(message(bytes.substr(0, 5)).find("too short"), std::string::npos);
  // A consistent CRC over inconsistent content: the bad field is named.
  auto with_crc = [](std::string b) {
    b.resize(b.size() - 4);
    const uLong crc = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size()));
    for (int i = 0; i < 4; ++i) b.push_back(static_cast<char>((crc >> (8 * i)) & 0xff));
    return b;
  };
  EXPECT_EQ(message(with_crc(bytes)), "no error");
  std::string dataset = bytes;
  dataset[12] = 9;
  EXPECT_NE(message(with_crc(dataset)).find("offset 13: bad dataset code 9"), std::string::npos) << message(with_crc(dataset));
  std::string magic = bytes;
  magic[0] = 'X';
  EXPECT_NE(message(with_crc(magic)).find("bad magic"), std::string::npos);
  std::string version = bytes;
  version[8] = 2;
  EXPECT_NE(message(with_crc(version)).find("unsupported version 2"), std::string::npos);
  std::string trailing = bytes;
  trailing.insert(trailing.size() - 4, "xx");
  EXPECT_NE(message(with_crc(trailing)).find("2 trailing bytes"), std::string::npos);
  EXPECT_THROW(read_sample_file("/nonexistent/sample.bin"), DatasetError);
}

TEST(SampleCodec, EmptyOutputsEncode) {
  Sample s = make_sample(testing::street_frame(1, 10, 0, 0, 0.f, "empty"), Origin::kSource);
  s.frame.points = {};
  s.point_origin.clear();
  const std::string bytes = encode_sample(s);
  EXPECT_EQ(decode_sample(bytes).frame.points.size(), 0);
}

// ------------------------------------------------------------------ in-process

TEST(PipelineDeterminism, SameKeySameBytesWhateverTheOrderOrThreads) {
  const auto pipeline = AugmentPipeline::from_file(kRoot + "/configs/augment/stage1_targetmix.yaml");
  const auto always = AugmentPipeline::from_file(kRoot + "/configs/augment/targetmix_always.yaml");
  constexpr std::uint64_t kSamples = 4;
  std::vector<SampleInputs> inputs;
  for (std::uint64_t i = 0; i < kSamples; ++i) inputs.push_back(synthetic().inputs(i));
  auto bytes_of = [&](const AugmentPipeline& p, std::uint64_t i) {
    return encode_sample(p.run(inputs[i], {7, 2, i}).sample);
  };
  for (const auto* p : {&pipeline, &always}) {
    std::vector<std::string> forward(kSamples), backward(kSamples), threaded(kSamples);
    for (std::uint64_t i = 0; i < kSamples; ++i) forward[i] = bytes_of(*p, i);
    for (std::uint64_t i = kSamples; i-- > 0;) backward[i] = bytes_of(*p, i);
    std::atomic<std::uint64_t> next{0};
    std::vector<std::thread> workers;
    for (int t = 0; t < 3; ++t)
      workers.emplace_back([&] {
        for (std::uint64_t i; (i = next.fetch_add(1)) < kSamples;) threaded[i] = bytes_of(*p, i);
      });
    for (auto& w : workers) w.join();
    EXPECT_EQ(forward, backward);
    EXPECT_EQ(forward, threaded);
    for (std::uint64_t i = 1; i < kSamples; ++i) EXPECT_NE(forward[i], forward[0]);
  }
  // Any key part changes the bytes of a mixed sample.
  const std::string base = encode_sample(always.run(inputs[1], {7, 2, 1}).sample);
  EXPECT_NE(encode_sample(always.run(inputs[1], {8, 2, 1}).sample), base);
  EXPECT_NE(encode_sample(always.run(inputs[1], {7, 3, 1}).sample), base);
  EXPECT_NE(encode_sample(always.run(inputs[1], {7, 2, 2}).sample), base);
}

// ------------------------------------------------------------------ processes

// The toda binary: $TODA_BIN_DIR/toda (ctest sets it), else <build>/bin/toda
// next to this test's <build>/tests/.
std::string toda_binary() {
  if (const char* dir = std::getenv("TODA_BIN_DIR")) return std::string(dir) + "/toda";
  return (fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "bin" / "toda").string();
}

// Starts `toda augment` writing `out`; returns the child's pid.
pid_t start_augment(const std::vector<std::string>& args, const std::string& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    std::FILE* f = std::freopen(log.c_str(), "w", stdout);
    if (f) dup2(fileno(stdout), STDERR_FILENO);
    std::vector<char*> argv;
    static std::string binary = toda_binary();
    argv.push_back(binary.data());
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(binary.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

int wait_for(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

struct Scratch {
  Scratch() : path(::testing::TempDir() + "/toda_pipeline_determinism_" + std::to_string(::getpid())) {
    fs::create_directories(path);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string path;
};

TEST(PipelineDeterminism, SeparateProcessesWriteTheInProcessBytes) {
  const std::string binary = toda_binary();
  ASSERT_TRUE(fs::exists(binary)) << binary << " is missing: build the `toda` target first";
  Scratch dir;
  const std::string pipeline = kRoot + "/configs/augment/targetmix_always.yaml";
  auto args = [&](const std::string& out, const char* seed) {
    return std::vector<std::string>{"augment", "--pipeline", pipeline, "--synthetic", kBenchmark, "--seed", seed,
                                    "--epoch", "3", "--index", "5", "--out", out};
  };
  // Two processes at once, the same sample.
  const pid_t a = start_augment(args(dir.path + "/a.bin", "11"), dir.path + "/a.log");
  const pid_t b = start_augment(args(dir.path + "/b.bin", "11"), dir.path + "/b.log");
  const int ra = wait_for(a), rb = wait_for(b);
  ASSERT_EQ(ra, 0) << read_file(dir.path + "/a.log");
  ASSERT_EQ(rb, 0) << read_file(dir.path + "/b.log");
  const std::string bytes_a = read_file(dir.path + "/a.bin");
  ASSERT_GT(bytes_a.size(), 1000u);
  EXPECT_EQ(bytes_a, read_file(dir.path + "/b.bin"));
  // The same bytes as this process builds.
  const auto p = AugmentPipeline::from_file(pipeline);
  EXPECT_EQ(bytes_a, encode_sample(p.run(synthetic().inputs(5), {11, 3, 5}).sample));
  // The summary on stdout names the fingerprint of those bytes.
  char hex[24];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(fingerprint(bytes_a)));
  EXPECT_NE(read_file(dir.path + "/a.log").find(hex), std::string::npos);
  // Bad input: a clear message and exit code 1.
  const pid_t bad = start_augment({"augment", "--pipeline", pipeline, "--out", dir.path + "/c.bin"}, dir.path + "/c.log");
  EXPECT_EQ(wait_for(bad), 1);
  EXPECT_NE(read_file(dir.path + "/c.log").find("no input"), std::string::npos) << read_file(dir.path + "/c.log");
  EXPECT_FALSE(fs::exists(dir.path + "/c.bin"));
}

}  // namespace
}  // namespace toda::augment
