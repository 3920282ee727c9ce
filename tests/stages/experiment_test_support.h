// Helpers of the stage tests: the tiny detector with a chosen heatmap bias
// (so an untrained teacher still emits boxes), street frames in the tiny
// model's range, and a scratch folder removed with `rm -rf` (torch-linked
// binaries avoid std::filesystem::remove_all).
#pragma once

#include <gtest/gtest.h>
#include <stdlib.h>
#include <torch/nn/module.h>
#include <ATen/Context.h>
#include <c10/core/GradMode.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "../augment/mix_test_scenes.h"
#include "augment/data/frame.h"
#include "model/centerpoint.h"
#include "model/detector_config.h"

namespace toda::stages::testing {

inline std::string source_path(const std::string& relative) { return std::string(TODA_SOURCE_DIR) + "/" + relative; }

inline toda::model::DetectorConfig tiny_config() {
  return toda::model::load_detector_config(source_path("configs/models/centerpoint_pillar_tiny.yaml"));
}

// The tiny detector with every heatmap output bias set to `heatmap_bias`.
inline toda::model::CenterPoint tiny_model(double heatmap_bias = -2.19, std::uint64_t seed = 3) {
  at::manual_seed(seed);
  toda::model::CenterPoint model(tiny_config());
  const c10::NoGradGuard no_grad;
  for (auto& p : model->named_parameters()) {
    const std::string& name = p.key();
    if (name.find(".hm.") != std::string::npos && name.size() > 5 && name.compare(name.size() - 5, 5, ".bias") == 0 &&
        p.value().numel() == 1) {
      p.value().fill_(heatmap_bias);
    }
  }
  return model;
}

// A street frame (nuScenes-like, cars with points) within the tiny range.
inline toda::data::Frame tiny_street(std::uint64_t seed, const std::string& id, int boxes = 5) {
  toda::data::Frame f = toda::augment::testing::street_frame(seed, 1500, boxes, 40, 0.5f, id);
  // Keep what the 64 m range holds.
  std::vector<Eigen::Index> keep;
  for (Eigen::Index i = 0; i < f.points.xyzi.rows(); ++i) {
    if (std::abs(f.points.xyzi(i, 0)) < 31.f && std::abs(f.points.xyzi(i, 1)) < 31.f) keep.push_back(i);
  }
  toda::data::PointCloud pc;
  pc.xyzi.resize(static_cast<Eigen::Index>(keep.size()), 4);
  for (std::size_t k = 0; k < keep.size(); ++k) pc.xyzi.row(static_cast<Eigen::Index>(k)) = f.points.xyzi.row(keep[k]);
  f.points = pc;
  std::vector<toda::data::Box3D> in_range;
  for (const auto& b : f.boxes)
    if (std::abs(b.center.x()) < 29 && std::abs(b.center.y()) < 29) in_range.push_back(b);
  f.boxes = in_range;
  return f;
}

struct ScratchFolder {
  explicit ScratchFolder(const std::string& name) {
    std::string templ = ::testing::TempDir() + "/toda_" + name + "_XXXXXX";
    std::vector<char> buf(templ.begin(), templ.end());
    buf.push_back('\0');
    if (!::mkdtemp(buf.data())) ADD_FAILURE() << "mkdtemp failed for " << templ;
    path = buf.data();
  }
  ~ScratchFolder() {
    const std::string cmd = "rm -rf '" + path + "'";
    if (std::system(cmd.c_str()) != 0) ADD_FAILURE() << "could not remove " << path;
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;
  std::string path;
};

}  // namespace toda::stages::testing
