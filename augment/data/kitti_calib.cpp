#include "augment/data/kitti_calib.h"

#include <spdlog/spdlog.h>

#include <Eigen/LU>

#include <cmath>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "augment/data/kitti_text.h"

namespace toda::data {

namespace {

using kitti::TextLine;

// A matrix is rejected as singular when |det| is below this; real KITTI
// rotations have |det| ~ 1.
constexpr double kMinAbsDeterminant = 1e-6;

template <int R, int C>
Eigen::Matrix<double, R, C> parse_matrix(const std::vector<std::string_view>& tokens, const std::string& at,
                                         const std::string& key) {
  constexpr int kCount = R * C;
  if (int(tokens.size()) - 1 != kCount)
    throw DatasetError(at + ": " + key + ": expected " + std::to_string(kCount) + " values, found " +
                       std::to_string(tokens.size() - 1));
  Eigen::Matrix<double, R, C> m;
  for (int i = 0; i < kCount; ++i)
    m(i / C, i % C) = kitti::parse_finite(tokens[std::size_t(i + 1)], at, key + " value " + std::to_string(i));
  return m;
}

Eigen::Matrix4d extend(const Matrix34d& m) {
  Eigen::Matrix4d out = Eigen::Matrix4d::Identity();
  out.topRows<3>() = m;
  return out;
}

void append_matrix(std::string& out, const char* key, const Eigen::MatrixXd& m) {
  out += key;
  out += ':';
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) {
      out += ' ';
      out += kitti::format_scientific(m(r, c), 12);
    }
  out += '\n';
}

}  // namespace

Eigen::Matrix4d KittiCalib::velo_to_rect() const {
  Eigen::Matrix4d r = Eigen::Matrix4d::Identity();
  r.topLeftCorner<3, 3>() = R0_rect;
  return r * extend(Tr_velo_to_cam);
}

Eigen::Matrix4d KittiCalib::rect_to_velo() const { return velo_to_rect().inverse(); }

Eigen::Vector3d KittiCalib::lidar_to_rect(const Eigen::Vector3d& p) const {
  return (velo_to_rect() * p.homogeneous()).head<3>();
}

Eigen::Vector3d KittiCalib::rect_to_lidar(const Eigen::Vector3d& p) const {
  return (rect_to_velo() * p.homogeneous()).head<3>();
}

KittiCalib default_kitti_calib() {
  constexpr double f = 721.5377, cx = 609.5593, cy = 172.854;
  auto projection = [&](double baseline_m) {
    Matrix34d p;
    p << f, 0, cx, f * baseline_m, 0, f, cy, 0, 0, 0, 1, 0;
    return p;
  };
  KittiCalib c;
  c.P0 = projection(0.0);
  c.P1 = projection(-0.54);
  c.P2 = projection(0.06);
  c.P3 = projection(-0.48);
  c.R0_rect = Eigen::Matrix3d::Identity();
  c.Tr_velo_to_cam << 0, -1, 0, 0, 0, 0, -1, -0.08, 1, 0, 0, -0.27;
  return c;
}

KittiCalib parse_kitti_calib(std::string_view text, const std::string& name) {
  KittiCalib calib;
  int p2_line = 0, r0_line = 0, tr_line = 0;
  int seen_line[7] = {0, 0, 0, 0, 0, 0, 0};  // P0 P1 P2 P3 R0 Tr Tr_imu
  for (const TextLine& line : kitti::split_lines(text)) {
    const std::vector<std::string_view> tokens = kitti::split_blanks(line.text);
    if (tokens.empty()) continue;
    const std::string at = kitti::where(name, line.number);
    const std::string_view head = tokens[0];
    if (head.size() < 2 || head.back() != ':')
      throw DatasetError(at + ": expected 'KEY:' at the start of the line, found " + kitti::quote_token(head));
    const std::string_view key = head.substr(0, head.size() - 1);
    int slot = -1;
    if (key == "P0") slot = 0;
    else if (key == "P1") slot = 1;
    else if (key == "P2") slot = 2;
    else if (key == "P3") slot = 3;
    else if (key == "R0_rect" || key == "R_rect") slot = 4;
    else if (key == "Tr_velo_to_cam" || key == "Tr_velo_cam") slot = 5;
    else if (key == "Tr_imu_to_velo" || key == "Tr_imu_velo") slot = 6;
    if (slot < 0) {
      spdlog::debug("{}: ignoring calibration key {}", at, kitti::quote_token(key));
      continue;
    }
    const std::string key_name(key);
    if (seen_line[slot] != 0)
      throw DatasetError(at + ": " + key_name + ": repeated (first on line " + std::to_string(seen_line[slot]) + ")");
    seen_line[slot] = line.number;
    switch (slot) {
      case 0: calib.P0 = parse_matrix<3, 4>(tokens, at, key_name); break;
      case 1: calib.P1 = parse_matrix<3, 4>(tokens, at, key_name); break;
      case 2: calib.P2 = parse_matrix<3, 4>(tokens, at, key_name); p2_line = line.number; break;
      case 3: calib.P3 = parse_matrix<3, 4>(tokens, at, key_name); break;
      case 4: {
        calib.R0_rect = parse_matrix<3, 3>(tokens, at, key_name);
        if (!(std::abs(calib.R0_rect.determinant()) >= kMinAbsDeterminant))
          throw DatasetError(at + ": " + key_name + ": singular matrix");
        r0_line = line.number;
        break;
      }
      case 5: {
        calib.Tr_velo_to_cam = parse_matrix<3, 4>(tokens, at, key_name);
        if (!(std::abs(calib.Tr_velo_to_cam.leftCols<3>().determinant()) >= kMinAbsDeterminant))
          throw DatasetError(at + ": " + key_name + ": singular rotation part");
        tr_line = line.number;
        break;
      }
      default: calib.Tr_imu_to_velo = parse_matrix<3, 4>(tokens, at, key_name); break;
    }
  }
  if (p2_line == 0) throw DatasetError(name + ": missing P2");
  if (r0_line == 0) throw DatasetError(name + ": missing R0_rect");
  if (tr_line == 0) throw DatasetError(name + ": missing Tr_velo_to_cam");
  if (!calib.rect_to_velo().allFinite())
    throw DatasetError(name + ": R0_rect * Tr_velo_to_cam (lines " + std::to_string(r0_line) + ", " +
                       std::to_string(tr_line) + ") has no finite inverse");
  return calib;
}

KittiCalib read_kitti_calib(const std::string& path) {
  return parse_kitti_calib(read_whole_file(path), path);
}

std::string format_kitti_calib(const KittiCalib& calib) {
  std::string out;
  if (calib.P0) append_matrix(out, "P0", *calib.P0);
  if (calib.P1) append_matrix(out, "P1", *calib.P1);
  append_matrix(out, "P2", calib.P2);
  if (calib.P3) append_matrix(out, "P3", *calib.P3);
  append_matrix(out, "R0_rect", calib.R0_rect);
  append_matrix(out, "Tr_velo_to_cam", calib.Tr_velo_to_cam);
  if (calib.Tr_imu_to_velo) append_matrix(out, "Tr_imu_to_velo", *calib.Tr_imu_to_velo);
  return out;
}

void write_kitti_calib(const std::string& path, const KittiCalib& calib) {
  write_file_atomically(path, format_kitti_calib(calib));
}

}  // namespace toda::data
