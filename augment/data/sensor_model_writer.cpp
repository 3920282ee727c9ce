#include "augment/data/sensor_model_writer.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"

namespace toda::data {

namespace {

constexpr double kDeg = M_PI / 180.0;

std::string number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

// Z-Y-X angles (yaw, pitch, roll) of a rotation R = Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Vector3d roll_pitch_yaw(const Eigen::Matrix3d& R) {
  const double pitch = std::asin(std::clamp(-R(2, 0), -1.0, 1.0));
  const double roll = std::atan2(R(2, 1), R(2, 2));
  const double yaw = std::atan2(R(1, 0), R(0, 0));
  return {roll, pitch, yaw};
}

void check_writable(const SensorModel& m) {
  const std::string who = "sensor model '" + m.name + "'";
  if (m.name.empty()) throw DatasetError("sensor model without a name cannot be written");
  if (m.inclinations.empty()) throw DatasetError(who + " has no beams");
  if (m.columns < 1) throw DatasetError(who + " has " + std::to_string(m.columns) + " columns");
  for (std::size_t b = 1; b < m.inclinations.size(); ++b)
    if (!(m.inclinations[b] < m.inclinations[b - 1]))
      throw DatasetError(who + ": inclinations are not strictly decreasing at beam " + std::to_string(b));
}

}  // namespace

std::string sensor_model_yaml(const SensorModel& m, const std::string& comment) {
  check_writable(m);
  std::ostringstream out;
  std::istringstream lines(comment);
  for (std::string line; std::getline(lines, line);) out << "# " << line << "\n";
  out << "name: " << m.name << "\n";
  out << "beams: " << m.beams() << "\n";
  out << "inclinations_deg:   # top beam first\n";
  for (double a : m.inclinations) out << "  - " << number(a / kDeg) << "\n";
  out << "points_per_channel: " << m.columns << "\n";
  out << "sweep_hz: " << number(m.sweep_hz) << "\n";
  const Eigen::Vector3d t = m.mount.translation();
  const Eigen::Vector3d rpy = roll_pitch_yaw(m.mount.linear());
  out << "mount:\n";
  out << "  x: " << number(t.x()) << "\n";
  out << "  y: " << number(t.y()) << "\n";
  out << "  z: " << number(t.z()) << "\n";
  out << "  roll_deg: " << number(rpy[0] / kDeg) << "\n";
  out << "  pitch_deg: " << number(rpy[1] / kDeg) << "\n";
  out << "  yaw_deg: " << number(rpy[2] / kDeg) << "\n";
  out << "range:\n";
  out << "  min: " << number(m.min_range) << "\n";
  out << "  max: " << number(m.max_range) << "\n";
  out << "noise:\n";
  out << "  range_sigma: " << number(m.range_noise_sigma) << "\n";
  out << "  dropout: " << number(m.dropout_probability) << "\n";
  out << "intensity:\n";
  out << "  normalisation: " << to_string(m.intensity.scale_kind) << "\n";
  out << "  scale: " << number(m.intensity.scale) << "\n";
  out << "  gamma: " << number(m.intensity.gamma) << "\n";
  out << "  falloff_exponent: " << number(m.intensity.falloff_exponent) << "\n";
  out << "  reference_range: " << number(m.intensity.reference_range) << "\n";
  out << "beam_divergence_mrad: " << number(m.beam_divergence * 1e3) << "\n";
  return out.str();
}

void write_sensor_model(const std::string& path, const SensorModel& model, const std::string& comment) {
  write_file_atomically(path, sensor_model_yaml(model, comment));
}

}  // namespace toda::data
