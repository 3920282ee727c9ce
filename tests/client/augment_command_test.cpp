// `toda augment` and `toda viz bev` run in-process through CLI11, and the
// input layer they share (client/augment_command.h).
#include "client/augment_command.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "augment/data/dataset.h"
#include "augment/data/synth/frame_synthesizer.h"
#include "augment/data/synth/synth_config.h"
#include "augment/pipeline_sample_codec.h"
#include "client/viz_command.h"

namespace toda::client {
namespace {

namespace fs = std::filesystem;

const std::string kRoot = TODA_SOURCE_DIR;
const std::string kBenchmark = kRoot + "/configs/benchmarks/synthetic_waymo_to_nuscenes.yaml";

struct Scratch {
  Scratch() : path(::testing::TempDir() + "/toda_augment_cmd_" + std::to_string(::getpid())) { fs::create_directories(path); }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string path;
};

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Runs `toda <args>` with the two commands registered; returns the exit code.
int run_cli(std::vector<std::string> args) {
  CLI::App app;
  app.require_subcommand(1);
  int exit_code = -1;
  add_augment_command(app, exit_code);
  add_viz_commands(app, exit_code);
  args.insert(args.begin(), "toda");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  app.parse(static_cast<int>(argv.size()), argv.data());
  return exit_code;
}

TEST(SampleSource, SyntheticSamplesPairSourceAndTargetFramesByIndex) {
  SampleSourceOptions o;
  o.synthetic = kBenchmark;
  const LoadedSample s = load_sample(o, 1203, true, false);
  const auto config = data::synth::load_synth_config(kBenchmark);
  // 1203 mod 1000 train frames = 203 for both domains.
  EXPECT_EQ(s.inputs.primary.frame.frame_id, data::synth::generate_frame(config.source, "train", 203).frame_id);
  ASSERT_TRUE(s.inputs.partner);
  EXPECT_EQ(s.inputs.partner->frame.frame_id, data::synth::generate_frame(config.target, "train", 203).frame_id);
  EXPECT_EQ(s.inputs.primary.point_origin.front(), augment::Origin::kSource);
  EXPECT_EQ(s.inputs.partner->point_origin.front(), augment::Origin::kTarget);
  EXPECT_TRUE(s.database.empty());
  o.primary_frame = 4;
  o.partner_frame = 6;
  o.database_frames = 2;
  const LoadedSample t = load_sample(o, 0, false, true);
  EXPECT_EQ(t.inputs.primary.frame.frame_id, data::synth::generate_frame(config.source, "train", 4).frame_id);
  EXPECT_FALSE(t.inputs.partner);
  EXPECT_EQ(t.database.size(), 2u);
}

TEST(SampleSource, ReadsTheGradientFile) {
  Scratch dir;
  SampleSourceOptions o;
  o.synthetic = kBenchmark;
  o.split = "val";
  const std::int64_t n = load_sample(o, 0, false, false).inputs.primary.frame.points.size();
  std::string bytes(static_cast<std::size_t>(n) * 12, '\0');
  for (std::int64_t i = 0; i < 3 * n; ++i) {
    const float v = static_cast<float>(i) * 0.5f;
    std::memcpy(&bytes[static_cast<std::size_t>(4 * i)], &v, 4);  // this machine is little-endian, as the format
  }
  o.gradient = dir.path + "/g.bin";
  std::ofstream(o.gradient, std::ios::binary) << bytes;
  o.pseudo_labelled = true;
  const LoadedSample s = load_sample(o, 0, false, false);
  ASSERT_TRUE(s.inputs.primary.gradient);
  EXPECT_EQ(s.inputs.primary.labels, augment::FrameLabels::kPseudo);
  EXPECT_EQ((*s.inputs.primary.gradient)(1, 2), 2.5f);
  EXPECT_EQ((*s.inputs.primary.gradient)(n - 1, 0), static_cast<float>(3 * (n - 1)) * 0.5f);
  std::ofstream(o.gradient, std::ios::binary) << "short";
  try {
    load_sample(o, 0, false, false);
    ADD_FAILURE() << "no error";
  } catch (const data::DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find("g.bin: 5 bytes"), std::string::npos) << e.what();
  }
}

TEST(SampleSource, BadOptionsSayWhatIsWrong) {
  auto message = [](const SampleSourceOptions& o) {
    try {
      load_sample(o, 0, true, false);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  SampleSourceOptions none;
  EXPECT_NE(message(none).find("no input"), std::string::npos);
  SampleSourceOptions both;
  both.synthetic = kBenchmark;
  both.primary = "kitti:/x";
  EXPECT_NE(message(both).find("not both"), std::string::npos);
  SampleSourceOptions bad;
  bad.primary = "lyft:/data";
  EXPECT_NE(message(bad).find("--primary 'lyft:/data'"), std::string::npos) << message(bad);
  bad.primary = "kitti";
  EXPECT_NE(message(bad).find("FORMAT:ROOT"), std::string::npos);
  bad.primary = "kitti:/nonexistent/kitti:train";
  EXPECT_NE(message(bad).find("/nonexistent/kitti"), std::string::npos) << message(bad);
  SampleSourceOptions past;
  past.synthetic = kBenchmark;
  past.primary_frame = 5000;
  EXPECT_NE(message(past).find("--primary-frame 5000 is past the 1000 frames"), std::string::npos) << message(past);
}

TEST(AugmentAndVizCommands, WriteTheSampleAndItsPicture) {
  Scratch dir;
  const std::string pipeline = kRoot + "/configs/augment/targetmix_always.yaml";
  ASSERT_EQ(run_cli({"augment", "--pipeline", pipeline, "--synthetic", kBenchmark, "--seed", "2", "--index", "1",
                     "--out", dir.path + "/s.bin"}),
            0);
  const augment::Sample s = augment::read_sample_file(dir.path + "/s.bin");
  EXPECT_GT(s.frame.points.size(), 1000);
  EXPECT_NE(s.frame.frame_id.find('+'), std::string::npos);  // a mix: "<source>+<target>"

  ASSERT_EQ(run_cli({"viz", "bev", "--sample", dir.path + "/s.bin", "--color", "origin", "--size", "128", "--out",
                     dir.path + "/s.png"}),
            0);
  const std::string png = read_file(dir.path + "/s.png");
  ASSERT_GT(png.size(), 33u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(png.substr(12, 4), "IHDR");
  EXPECT_EQ(png.substr(16, 8), std::string("\0\0\0\x80\0\0\0\x80", 8));  // 128 x 128

  // The same picture straight from the pipeline, and a plain scan.
  EXPECT_EQ(run_cli({"viz", "bev", "--synthetic", kBenchmark, "--pipeline", pipeline, "--seed", "2", "--index", "1",
                     "--size", "64", "--out", dir.path + "/p.png"}),
            0);
  EXPECT_EQ(run_cli({"viz", "bev", "--synthetic", kBenchmark, "--show", "partner", "--size", "64", "--color", "height",
                     "--out", dir.path + "/t.png"}),
            0);
  // Errors: exit code 1, nothing written.
  EXPECT_EQ(run_cli({"viz", "bev", "--sample", dir.path + "/s.bin", "--pipeline", pipeline, "--out", dir.path + "/x.png"}), 1);
  EXPECT_FALSE(fs::exists(dir.path + "/x.png"));
  std::ofstream(dir.path + "/bad.yaml") << "ops:\n  - op: target_mix\n    p_tm: 2\n";
  EXPECT_EQ(run_cli({"augment", "--pipeline", dir.path + "/bad.yaml", "--synthetic", kBenchmark, "--out",
                     dir.path + "/y.bin"}),
            1);
  EXPECT_FALSE(fs::exists(dir.path + "/y.bin"));
  EXPECT_THROW(run_cli({"viz", "bev", "--color", "rainbow", "--out", dir.path + "/z.png"}), CLI::ValidationError);
}

}  // namespace
}  // namespace toda::client
