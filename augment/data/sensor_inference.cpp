#include "augment/data/sensor_inference.h"

#include <spdlog/spdlog.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <cstdint>
#include <map>
#include <numeric>
#include <unordered_map>

namespace toda::data {

namespace {

constexpr double kDeg = M_PI / 180.0;
constexpr double kElevationLo = -60.0 * kDeg;  // elevations histogrammed over [-60, 60] deg
constexpr double kElevationHi = 60.0 * kDeg;
constexpr double kNearestReturn = 1.5;          // metres: nearer returns say little about the beam cones

// ---- Returns and the ground --------------------------------------------------------------------

struct Returns {
  std::vector<Eigen::Vector3d> p;  // the scans' coordinates
  std::vector<int> scan;
  std::vector<std::int16_t> ring;  // empty unless every scan has a ring channel
  std::vector<float> time;         // empty unless every scan has a time channel
  std::vector<float> intensity;
};

struct Plane {
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  double d = 0;  // n . p + d = 0
  double distance(const Eigen::Vector3d& p) const { return n.dot(p) + d; }
};

// A small deterministic generator for RANSAC (the estimate is a pure function of the scans).
struct Lcg {
  std::uint64_t s = 0x9E3779B97F4A7C15ULL;
  std::size_t below(std::size_t n) {
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<std::size_t>((s >> 33) % n);
  }
};

Plane fit_plane_lsq(const std::vector<Eigen::Vector3d>& pts) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Plane plane;
  plane.n = eig.eigenvectors().col(0);
  if (plane.n.z() < 0) plane.n = -plane.n;
  plane.d = -plane.n.dot(mean);
  return plane;
}

// One scan's ground near the sensor: the lowest return of each 1 m cell between 2 and 20 m
// from the scan's origin, a RANSAC plane through them (normal within 25 deg of z), refined by
// least squares on its inliers. Throws when no plane holds 20 cells.
Plane fit_ground(const std::vector<Eigen::Vector3d>& pts, std::size_t scan_index) {
  std::unordered_map<std::int64_t, Eigen::Vector3d> cells;
  for (const auto& p : pts) {
    const double rho = p.head<2>().norm();
    if (rho > 20.0 || rho < 2.0) continue;
    const std::int64_t key =
        static_cast<std::int64_t>(std::floor(p.x())) * 100003 + static_cast<std::int64_t>(std::floor(p.y()));
    auto it = cells.find(key);
    if (it == cells.end() || p.z() < it->second.z()) cells[key] = p;
  }
  std::vector<Eigen::Vector3d> lowest;
  for (const auto& [key, p] : cells) lowest.push_back(p);
  std::sort(lowest.begin(), lowest.end(), [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return a.x() != b.x() ? a.x() < b.x() : a.y() < b.y();
  });
  const std::string which = "sensor inference: scan " + std::to_string(scan_index) + " has no ground plane: ";
  if (lowest.size() < 30)
    throw SensorInferenceError(which + "only " + std::to_string(lowest.size()) +
                               " 1 m cells hold returns between 2 and 20 m (at least 30 are needed)");
  Lcg rng;
  Plane best;
  std::size_t best_inliers = 0;
  for (int it = 0; it < 300; ++it) {
    const Eigen::Vector3d& a = lowest[rng.below(lowest.size())];
    const Eigen::Vector3d& b = lowest[rng.below(lowest.size())];
    const Eigen::Vector3d& c = lowest[rng.below(lowest.size())];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-6) continue;
    n.normalize();
    if (n.z() < 0) n = -n;
    if (n.z() < std::cos(25.0 * kDeg)) continue;
    const Plane candidate{n, -n.dot(a)};
    std::size_t inliers = 0;
    for (const auto& p : lowest) inliers += std::abs(candidate.distance(p)) < 0.1;
    if (inliers > best_inliers) {
      best_inliers = inliers;
      best = candidate;
    }
  }
  if (best_inliers < 20)
    throw SensorInferenceError(which + "no plane holds 20 of the " + std::to_string(lowest.size()) +
                               " lowest returns per 1 m cell");
  for (const double tolerance : {0.1, 0.06}) {
    std::vector<Eigen::Vector3d> inliers;
    for (const auto& p : lowest)
      if (std::abs(best.distance(p)) < tolerance) inliers.push_back(p);
    best = fit_plane_lsq(inliers);
  }
  return best;
}

// ---- The sensor's pose in the scans' coordinates and the elevations it sees -------------------------------------------

struct Pose {
  std::array<double, 5> v{0.0, 0.0, 1.8, 0.0, 0.0};  // origin x, y, z; roll, pitch
  Eigen::Vector3d origin() const { return {v[0], v[1], v[2]}; }
  Eigen::Matrix3d rotation() const {  // sensor -> scan
    return (Eigen::AngleAxisd(v[4], Eigen::Vector3d::UnitY()) * Eigen::AngleAxisd(v[3], Eigen::Vector3d::UnitX()))
        .toRotationMatrix();
  }
};

struct View {  // a pose ready to look through
  Eigen::Vector3d origin;
  Eigen::Matrix3d to_sensor;
  explicit View(const Pose& pose) : origin(pose.origin()), to_sensor(pose.rotation().transpose()) {}
  Eigen::Vector3d sensor(const Eigen::Vector3d& p) const { return to_sensor * (p - origin); }
};

double elevation_of(const Eigen::Vector3d& q) { return std::atan2(q.z(), std::sqrt(q.x() * q.x() + q.y() * q.y())); }

// How much of the linearly binned elevation histogram lies in structure finer than ~4 bins (the
// squared difference to its Gaussian-smoothed self, over the squared total): high when the
// elevations seen from `pose` fall on sharp cones. The smoothing keeps one broad pile-up (every
// ground return at elevation ~0 when the origin sits on the ground) from scoring.
double sharpness(const Pose& pose, const std::vector<Eigen::Vector3d>& pts, double bin) {
  const View view(pose);
  const std::size_t bins = static_cast<std::size_t>((kElevationHi - kElevationLo) / bin) + 2;
  std::vector<double> h(bins, 0.0);
  double total = 0;
  for (const auto& p : pts) {
    const Eigen::Vector3d q = view.sensor(p);
    if (q.squaredNorm() < kNearestReturn * kNearestReturn) continue;
    const double u = (elevation_of(q) - kElevationLo) / bin;
    if (!(u >= 0) || u >= static_cast<double>(bins - 1)) continue;
    const std::size_t i = static_cast<std::size_t>(u);
    const double f = u - static_cast<double>(i);
    h[i] += 1.0 - f;
    h[i + 1] += f;
    total += 1.0;
  }
  if (total == 0) return 0;
  constexpr int kRadius = 12;  // the kernel: sigma 4 bins, cut at 3 sigma
  std::array<double, 2 * kRadius + 1> kernel;
  double ksum = 0;
  for (int k = -kRadius; k <= kRadius; ++k) ksum += kernel[static_cast<std::size_t>(k + kRadius)] = std::exp(-k * k / 32.0);
  double s = 0;
  for (std::size_t i = 0; i < bins; ++i) {
    double smooth = 0;
    for (int k = -kRadius; k <= kRadius; ++k) {
      const std::ptrdiff_t j = static_cast<std::ptrdiff_t>(i) + k;
      if (j >= 0 && j < static_cast<std::ptrdiff_t>(bins)) smooth += kernel[static_cast<std::size_t>(k + kRadius)] * h[static_cast<std::size_t>(j)];
    }
    const double d = h[i] - smooth / ksum;
    s += d * d;
  }
  return s / (total * total);
}

double median_of(std::vector<double>& v) {
  if (v.empty()) return 0;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  return v[mid];
}

// ---- The first pose: the innermost ground ring, then the origin's height -----------------------

// Per scan and 1 deg sector around `centre`, the nearest ground return (within 0.12 m of that
// scan's plane, 1.5 to 40 m away): on locally flat ground, the lowest beam's ring.
std::vector<Eigen::Vector3d> inner_ring(const Returns& r, const std::vector<Plane>& planes,
                                        const Eigen::Vector2d& centre) {
  std::vector<std::pair<double, std::size_t>> nearest(planes.size() * 360, {1e30, 0});
  for (std::size_t i = 0; i < r.p.size(); ++i) {
    const Eigen::Vector3d& p = r.p[i];
    if (std::abs(planes[static_cast<std::size_t>(r.scan[i])].distance(p)) > 0.12) continue;
    const Eigen::Vector2d d = p.head<2>() - centre;
    const double rho = d.norm();
    if (rho < kNearestReturn || rho > 40.0) continue;
    const int sector = std::min(359, static_cast<int>((std::atan2(d.y(), d.x()) + M_PI) / (2 * M_PI) * 360));
    auto& slot = nearest[static_cast<std::size_t>(r.scan[i]) * 360 + static_cast<std::size_t>(sector)];
    if (rho < slot.first) slot = {rho, i};
  }
  std::vector<Eigen::Vector3d> ring;
  for (const auto& [rho, i] : nearest)
    if (rho < 1e30) ring.push_back(r.p[i]);
  return ring;
}

struct RingFit {
  Pose pose;
  double inclination = 0;
  double sigma = 0;
};

// Gauss-Newton on (x, y, roll, pitch, the ring's inclination) with the origin's z fixed: every
// ring return at one elevation. Each iteration uses only the returns within 3 robust sigma
// (1.4826 MAD) of the ring (others are another beam, where the lowest was occluded or
// dropped). On flat ground the ring alone cannot tell the height from the inclination; the
// caller profiles the height.
RingFit fit_ring(const std::vector<Eigen::Vector3d>& ring, const Pose& start, int iterations) {
  RingFit fit;
  fit.pose = start;
  constexpr std::array<int, 4> kParams{0, 1, 3, 4};
  constexpr double kStep[5] = {1e-4, 1e-4, 0, 1e-6, 1e-6};
  std::vector<double> r(ring.size()), deviations;
  for (int it = 0; it <= iterations; ++it) {
    const View view(fit.pose);
    for (std::size_t i = 0; i < ring.size(); ++i) r[i] = elevation_of(view.sensor(ring[i]));
    if (it == 0) {
      std::vector<double> copy = r;
      fit.inclination = median_of(copy);
    }
    deviations.clear();
    for (double& x : r) deviations.push_back(std::abs(x -= fit.inclination));
    fit.sigma = std::max(1e-7, 1.4826 * median_of(deviations));
    if (it == iterations) break;
    const double keep = std::max(3 * fit.sigma, 0.01 * kDeg);
    std::array<View, 8> shifted{view, view, view, view, view, view, view, view};
    for (std::size_t k = 0; k < 4; ++k)
      for (int sgn = 0; sgn < 2; ++sgn) {
        Pose p = fit.pose;
        p.v[static_cast<std::size_t>(kParams[k])] += sgn ? -kStep[kParams[k]] : kStep[kParams[k]];
        shifted[2 * k + static_cast<std::size_t>(sgn)] = View(p);
      }
    Eigen::Matrix<double, 5, 5> A = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> g = Eigen::Matrix<double, 5, 1>::Zero();
    int used = 0;
    for (std::size_t i = 0; i < ring.size(); ++i) {
      if (std::abs(r[i]) > keep) continue;
      Eigen::Matrix<double, 5, 1> J;
      for (std::size_t k = 0; k < 4; ++k)
        J[static_cast<Eigen::Index>(k)] =
            (elevation_of(shifted[2 * k].sensor(ring[i])) - elevation_of(shifted[2 * k + 1].sensor(ring[i]))) /
            (2 * kStep[kParams[k]]);
      J[4] = -1;
      A += J * J.transpose();
      g += J * r[i];
      ++used;
    }
    if (used < 20) break;
    for (int k = 0; k < 5; ++k) A(k, k) += 1e-12 * (A(k, k) + 1.0);
    Eigen::Matrix<double, 5, 1> delta = A.ldlt().solve(-g);
    if (!delta.allFinite()) break;
    // Steps of at most 0.5 m and 2 deg: far from the solution the linearisation is poor.
    const double scale = std::min({1.0, 0.5 / std::max(1e-12, delta.head<2>().norm()),
                                   2.0 * kDeg / std::max(1e-12, delta.segment<2>(2).norm())});
    delta *= scale;
    for (std::size_t k = 0; k < 4; ++k) fit.pose.v[static_cast<std::size_t>(kParams[k])] += delta[static_cast<Eigen::Index>(k)];
    fit.inclination += delta[4];
  }
  return fit;
}

// The first pose: x, y and tilt from the innermost ground ring, the origin's height from the
// profile of the elevation sharpness over heights (each with its own ring fit).
Pose initial_pose(const Returns& r, const std::vector<Plane>& planes, const std::vector<Eigen::Vector3d>& sample,
                  const SensorInferenceOptions& o) {
  Eigen::Vector2d centre(0, 0);
  double ground_z = 0;  // the planes' mean height under the scans' origin
  for (const Plane& p : planes) ground_z += -p.d / p.n.z() / static_cast<double>(planes.size());
  Pose nominal;
  nominal.v[2] = ground_z + 1.8;
  RingFit fit;
  for (int pass = 0; pass < 4; ++pass) {
    const std::vector<Eigen::Vector3d> ring = inner_ring(r, planes, centre);
    if (ring.size() < 50)
      throw SensorInferenceError("sensor inference: no ground ring around the sensor: " + std::to_string(ring.size()) +
                                 " ground returns nearest the origin (at least 50 are needed; does the lowest beam "
                                 "reach the ground within 40 m?)");
    fit = fit_ring(ring, nominal, 10);
    nominal = fit.pose;
    centre = fit.pose.origin().head<2>();
  }
  const std::vector<Eigen::Vector3d> ring = inner_ring(r, planes, centre);
  double best_score = -1;
  Pose best = fit.pose;
  const auto try_height = [&](double z) {
    Pose start = fit.pose;
    start.v[2] = z;
    const RingFit f = fit_ring(ring, start, 6);
    if ((f.pose.origin().head<2>() - centre).norm() > 1.0 || std::hypot(f.pose.v[3], f.pose.v[4]) > 15 * kDeg) return;
    const double score = sharpness(f.pose, sample, 0.02 * kDeg);
    if (score > best_score) {
      best_score = score;
      best = f.pose;
    }
  };
  for (double h = o.search_height_m[0]; h <= o.search_height_m[1] + 1e-9; h += 0.05) try_height(ground_z + h);
  const double coarse = best.v[2];
  for (double dz = -0.06; dz <= 0.06 + 1e-9; dz += 0.01) try_height(coarse + dz);
  // Polish: coordinate searches of the sharpness itself around that pose, close enough now for
  // its narrow peak (a beam spacing's worth of tilt, a few centimetres).
  std::array<double, 5> span{0.1, 0.1, 0.04, 0.4 * kDeg, 0.4 * kDeg};
  for (int level = 0; level < 3; ++level) {
    for (int sweep = 0; sweep < 2; ++sweep)
      for (std::size_t k = 0; k < 5; ++k) {
        const double centre_k = best.v[k];
        for (int step = -6; step <= 6; ++step) {
          Pose trial = best;
          trial.v[k] = centre_k + span[k] * step / 6.0;
          const double score = sharpness(trial, sample, 0.02 * kDeg);
          if (score > best_score) {
            best_score = score;
            best = trial;
          }
        }
      }
    for (double& x : span) x /= 4;
  }
  spdlog::debug("sensor inference: first pose ({:.3f}, {:.3f}, {:.3f}), roll {:.3f} pitch {:.3f} deg", best.v[0],
                best.v[1], best.v[2], best.v[3] / kDeg, best.v[4] / kDeg);
  return best;
}

// ---- Beams -----------------------------------------------------------------------------------------

struct Cluster {
  double median = 0, spread = 0;
  std::int64_t points = 0;
  double width = 0;  // radians covered by its bins
};


// Runs of 0.01 deg bins holding at least `min_count` elevations (gaps of one bin bridged),
// top first; each run's median and robust spread.
std::vector<Cluster> elevation_clusters(const std::vector<double>& elevations, std::vector<double>* counts_out,
                                        double* bin_out) {
  const double bin = 0.01 * kDeg;
  const std::size_t bins = static_cast<std::size_t>((kElevationHi - kElevationLo) / bin) + 1;
  std::vector<double> counts(bins, 0.0);
  for (double e : elevations) {
    const double u = (e - kElevationLo) / bin;
    if (u >= 0 && u < static_cast<double>(bins)) counts[static_cast<std::size_t>(u)] += 1;
  }
  const double min_count = std::max(2.0, 2e-6 * static_cast<double>(elevations.size()));
  std::vector<std::pair<std::size_t, std::size_t>> runs;  // [first, last] bins
  for (std::size_t i = 0; i < bins; ++i) {
    if (counts[i] < min_count) continue;
    if (!runs.empty() && i <= runs.back().second + 2) runs.back().second = i;
    else runs.push_back({i, i});
  }
  std::vector<std::vector<double>> members(runs.size());
  for (double e : elevations) {
    const double u = (e - kElevationLo) / bin;
    if (!(u >= 0) || u >= static_cast<double>(bins)) continue;
    const std::size_t i = static_cast<std::size_t>(u);
    auto it = std::upper_bound(runs.begin(), runs.end(), i,
                               [](std::size_t x, const std::pair<std::size_t, std::size_t>& r) { return x < r.first; });
    if (it == runs.begin()) continue;
    --it;
    if (i <= it->second) members[static_cast<std::size_t>(it - runs.begin())].push_back(e);
  }
  std::vector<Cluster> clusters;
  const std::int64_t min_points =
      std::max<std::int64_t>(10, static_cast<std::int64_t>(1e-5 * static_cast<double>(elevations.size())));
  for (std::size_t r = runs.size(); r-- > 0;) {  // top first
    auto& m = members[r];
    if (static_cast<std::int64_t>(m.size()) < min_points) continue;
    Cluster c;
    c.points = static_cast<std::int64_t>(m.size());
    c.median = median_of(m);
    std::vector<double> dev(m.size());
    for (std::size_t i = 0; i < m.size(); ++i) dev[i] = std::abs(m[i] - c.median);
    c.spread = 1.4826 * median_of(dev);
    c.width = static_cast<double>(runs[r].second - runs[r].first + 1) * bin;
    clusters.push_back(c);
  }
  if (counts_out) *counts_out = std::move(counts);
  if (bin_out) *bin_out = bin;
  return clusters;
}

// Index of the beam nearest `e` in a strictly decreasing table.
std::size_t nearest_beam(const std::vector<double>& incl, double e) {
  const auto it = std::lower_bound(incl.begin(), incl.end(), e, std::greater<double>());
  if (it == incl.begin()) return 0;
  if (it == incl.end()) return incl.size() - 1;
  const std::size_t below = static_cast<std::size_t>(it - incl.begin());
  return (incl[below - 1] - e) <= (e - incl[below]) ? below - 1 : below;
}

// Half the gap to the nearer neighbour of beam b.
double half_gap(const std::vector<double>& incl, std::size_t b) {
  double g = 1e9;
  if (b > 0) g = std::min(g, incl[b - 1] - incl[b]);
  if (b + 1 < incl.size()) g = std::min(g, incl[b] - incl[b + 1]);
  return g == 1e9 ? 1.0 * kDeg : g / 2;
}

struct Refinement {
  Eigen::Matrix<double, 5, 1> pose_se = Eigen::Matrix<double, 5, 1>::Constant(1e9);
  double residual_sigma = 0;
};

// Gauss-Newton on the pose and every beam inclination: each return assigned to its nearest
// beam (within 0.8 of half the gap) contributes elevation(pose) - inclination[b] = 0.
Refinement refine_pose(Pose& pose, std::vector<double>& incl, const std::vector<Eigen::Vector3d>& pts) {
  const std::array<double, 5> step{1e-4, 1e-4, 1e-4, 1e-6, 1e-6};
  const int B = static_cast<int>(incl.size());
  const int n = 5 + B;
  Refinement out;
  double sigma = 0.05 * kDeg;
  for (int iter = 0; iter < 4; ++iter) {
    const View view(pose);
    std::array<View, 10> shifted{view, view, view, view, view, view, view, view, view, view};
    for (int k = 0; k < 5; ++k)
      for (int sgn = 0; sgn < 2; ++sgn) {
        Pose p = pose;
        p.v[k] += sgn ? -step[k] : step[k];
        shifted[2 * k + sgn] = View(p);
      }
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
    double sq = 0, wsum = 0;
    std::int64_t used = 0;
    for (const auto& p : pts) {
      const Eigen::Vector3d q = view.sensor(p);
      if (q.squaredNorm() < kNearestReturn * kNearestReturn) continue;
      const double e = elevation_of(q);
      const std::size_t b = nearest_beam(incl, e);
      const double r = e - incl[b];
      if (std::abs(r) > 0.8 * half_gap(incl, b)) continue;
      Eigen::Matrix<double, 5, 1> J;
      for (int k = 0; k < 5; ++k)
        J[k] = (elevation_of(shifted[2 * k].sensor(p)) - elevation_of(shifted[2 * k + 1].sensor(p))) / (2 * step[k]);
      const double w = std::abs(r) < 2.5 * sigma ? 1.0 : 2.5 * sigma / std::abs(r);  // Huber
      const int col = 5 + static_cast<int>(b);
      A.topLeftCorner<5, 5>() += w * J * J.transpose();
      A.block(0, col, 5, 1) -= w * J;
      A.block(col, 0, 1, 5) -= w * J.transpose();
      A(col, col) += w;
      g.head<5>() += w * J * r;
      g[col] -= w * r;
      sq += w * r * r;
      wsum += w;
      ++used;
    }
    if (used < n * 3) break;
    for (int i = 0; i < n; ++i) A(i, i) += 1e-12 * (A(i, i) + 1.0);
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
    const Eigen::VectorXd delta = ldlt.solve(-g);
    if (!delta.allFinite()) break;
    for (int k = 0; k < 5; ++k) pose.v[k] += delta[k];
    for (int b = 0; b < B; ++b) incl[static_cast<std::size_t>(b)] += delta[5 + b];
    std::sort(incl.begin(), incl.end(), std::greater<double>());
    sigma = std::max(1e-7, std::sqrt(sq / std::max(1.0, wsum)));
    const Eigen::MatrixXd cov = ldlt.solve(Eigen::MatrixXd::Identity(n, n)) * sigma * sigma;
    for (int k = 0; k < 5; ++k) out.pose_se[k] = std::sqrt(std::max(0.0, cov(k, k)));
    out.residual_sigma = sigma;
  }
  return out;
}

// ---- Columns -------------------------------------------------------------------------------------

// The returns of one beam in one scan: azimuths (sensor frame) and ranges.
struct BeamTrack {
  std::vector<double> azimuth;
  std::vector<float> range;
};

struct ColumnEstimate {
  int columns = 0;
  double resultant = 0, confidence = 0;
  std::vector<double> phase;  // per track: arg of its comb sum at `columns`
};

ColumnEstimate estimate_columns(const std::vector<BeamTrack>& tracks, InferenceEvidence& evidence) {
  // First count: the mode of the steps between neighbouring returns.
  const double step_bin = 0.001 * kDeg;
  const std::size_t step_bins = static_cast<std::size_t>(3.0 * kDeg / step_bin);
  std::vector<double> steps(step_bins, 0.0);
  for (const BeamTrack& t : tracks) {
    std::vector<double> a = t.azimuth;
    std::sort(a.begin(), a.end());
    for (std::size_t i = 1; i < a.size(); ++i) {
      const double d = a[i] - a[i - 1];
      if (d > 1e-7 && d < 3.0 * kDeg) steps[std::min(step_bins - 1, static_cast<std::size_t>(d / step_bin))] += 1;
    }
  }
  evidence.step_bin = step_bin;
  evidence.azimuth_step_counts = steps;
  const std::size_t mode = static_cast<std::size_t>(std::max_element(steps.begin(), steps.end()) - steps.begin());
  if (steps[mode] < 10) throw SensorInferenceError("sensor inference: too few neighbouring returns within a beam to measure the azimuth step");
  double num = 0, den = 0;
  for (std::size_t i = mode > 2 ? mode - 2 : 0; i <= std::min(step_bins - 1, mode + 2); ++i) {
    num += steps[i] * (static_cast<double>(i) + 0.5) * step_bin;
    den += steps[i];
  }
  const double first = 2 * M_PI / (num / den);
  // The comb: the integer count within 2.5 % whose exp(i C azimuth) aligns each track best.
  const int lo = std::max(1, static_cast<int>(std::floor(first * 0.975)));
  const int hi = static_cast<int>(std::ceil(first * 1.025));
  const int K = hi - lo + 1;
  std::vector<double> score(static_cast<std::size_t>(K), 0.0);
  double total = 0;
  for (const BeamTrack& t : tracks) {
    std::vector<std::complex<double>> z(t.azimuth.size()), s(t.azimuth.size());
    for (std::size_t i = 0; i < z.size(); ++i) {
      z[i] = std::polar(1.0, lo * t.azimuth[i]);
      s[i] = std::polar(1.0, t.azimuth[i]);
    }
    for (int k = 0; k < K; ++k) {
      std::complex<double> sum = 0;
      for (std::size_t i = 0; i < z.size(); ++i) {
        sum += z[i];
        z[i] *= s[i];
      }
      score[static_cast<std::size_t>(k)] += std::abs(sum);
    }
    total += static_cast<double>(t.azimuth.size());
  }
  ColumnEstimate out;
  int best = 0;
  for (int k = 0; k < K; ++k) {
    score[static_cast<std::size_t>(k)] /= std::max(1.0, total);
    evidence.comb.push_back({lo + k, score[static_cast<std::size_t>(k)]});
    if (score[static_cast<std::size_t>(k)] > score[static_cast<std::size_t>(best)]) best = k;
  }
  double other = 0;
  for (int k = 0; k < K; ++k)
    if (k != best) other = std::max(other, score[static_cast<std::size_t>(k)]);
  out.columns = lo + best;
  out.resultant = score[static_cast<std::size_t>(best)];
  out.confidence = std::clamp(out.resultant - other, 0.0, 1.0);
  for (const BeamTrack& t : tracks) {
    std::complex<double> sum = 0;
    for (double a : t.azimuth) sum += std::polar(1.0, out.columns * a);
    out.phase.push_back(std::arg(sum));
  }
  return out;
}

// Among cells whose two azimuth neighbours returned at similar ranges, the share without a return.
std::pair<double, std::int64_t> measure_dropout(const std::vector<BeamTrack>& tracks, const ColumnEstimate& c) {
  std::int64_t holes = 0, eligible = 0;
  std::vector<float> by_column(static_cast<std::size_t>(c.columns));
  for (std::size_t t = 0; t < tracks.size(); ++t) {
    std::fill(by_column.begin(), by_column.end(), -1.f);
    const BeamTrack& track = tracks[t];
    for (std::size_t i = 0; i < track.azimuth.size(); ++i) {
      long k = std::lround((c.columns * track.azimuth[i] - c.phase[t]) / (2 * M_PI));
      k %= c.columns;
      if (k < 0) k += c.columns;
      float& slot = by_column[static_cast<std::size_t>(k)];
      if (slot < 0) slot = track.range[i];
    }
    for (int k = 0; k < c.columns; ++k) {
      const float a = by_column[static_cast<std::size_t>((k + c.columns - 1) % c.columns)];
      const float b = by_column[static_cast<std::size_t>((k + 1) % c.columns)];
      if (a <= 0 || b <= 0 || std::abs(a - b) > 0.03f * std::min(a, b) + 0.05f) continue;
      ++eligible;
      holes += by_column[static_cast<std::size_t>(k)] < 0;
    }
  }
  return {eligible ? static_cast<double>(holes) / static_cast<double>(eligible) : 0.0, eligible};
}

// ---- Putting it together ----------------------------------------------------------------------------

Returns collect_returns(const std::vector<Frame>& scans) {
  Returns out;
  const bool rings = std::all_of(scans.begin(), scans.end(), [](const Frame& f) { return f.points.has_ring(); });
  const bool times = std::all_of(scans.begin(), scans.end(), [](const Frame& f) { return f.points.has_time(); });
  for (std::size_t s = 0; s < scans.size(); ++s) {
    const PointCloud& pc = scans[s].points;
    for (Eigen::Index i = 0; i < pc.xyzi.rows(); ++i) {
      const Eigen::Vector3d p = pc.xyzi.row(i).head<3>().cast<double>().transpose();
      if (!p.allFinite()) continue;
      out.p.push_back(p);
      out.scan.push_back(static_cast<int>(s));
      out.intensity.push_back(pc.xyzi(i, 3));
      if (rings) out.ring.push_back(pc.ring[static_cast<std::size_t>(i)]);
      if (times) out.time.push_back(pc.time[static_cast<std::size_t>(i)]);
    }
  }
  return out;
}

std::vector<Eigen::Vector3d> every_kth(const std::vector<Eigen::Vector3d>& pts, std::int64_t wanted) {
  const std::size_t k = std::max<std::size_t>(1, pts.size() / static_cast<std::size_t>(std::max<std::int64_t>(1, wanted)));
  std::vector<Eigen::Vector3d> out;
  for (std::size_t i = 0; i < pts.size(); i += k) out.push_back(pts[i]);
  return out;
}

std::vector<double> elevations_seen(const Pose& pose, const std::vector<Eigen::Vector3d>& pts) {
  const View view(pose);
  std::vector<double> e;
  e.reserve(pts.size());
  for (const auto& p : pts) {
    const Eigen::Vector3d q = view.sensor(p);
    if (q.squaredNorm() >= kNearestReturn * kNearestReturn) e.push_back(elevation_of(q));
  }
  return e;
}

// Beams from the clusters; throws when the elevations show no beam structure.
std::vector<Cluster> beam_clusters(const std::vector<double>& elevations, InferenceEvidence* evidence) {
  double bin = 0;
  std::vector<double> counts;
  std::vector<Cluster> clusters = elevation_clusters(elevations, &counts, &bin);
  double widest = 0;
  for (const Cluster& c : clusters) widest = std::max(widest, c.width);
  if (clusters.size() < 2 || widest > 2.0 * kDeg) {
    char buf[320];
    std::snprintf(buf, sizeof(buf),
                  "sensor inference: the elevations show no separate beams (%zu clusters, the widest %.2f deg "
                  "wide): a solid-state or non-repetitive scanning LiDAR has no beam table to infer, and points "
                  "from several sensors or a moving sensor mix their cones",
                  clusters.size(), widest / kDeg);
    throw SensorInferenceError(buf);
  }
  if (evidence) {
    evidence->elevation_min = kElevationLo;
    evidence->elevation_bin = bin;
    evidence->elevation_counts = std::move(counts);
  }
  return clusters;
}

std::vector<double> medians(const std::vector<Cluster>& clusters) {
  std::vector<double> incl;
  for (const Cluster& c : clusters) incl.push_back(c.median);
  return incl;
}

double normal_tail(double x) { return 0.5 * std::erfc(x / std::sqrt(2.0)); }

}  // namespace

SensorInference infer_sensor(const std::vector<Frame>& scans, const SensorInferenceOptions& options) {
  if (scans.empty()) throw SensorInferenceError("sensor inference: no scans given (at least one is needed)");
  std::int64_t finite = 0;
  for (const Frame& f : scans) finite += f.points.size();
  if (finite < options.min_points)
    throw SensorInferenceError("sensor inference: too few scans: " + std::to_string(scans.size()) + " scan(s) hold " +
                               std::to_string(finite) + " returns, at least " + std::to_string(options.min_points) +
                               " are needed (give more scans)");
  SensorInference out;
  out.scans = static_cast<int>(scans.size());

  // 1. The ground under each scan.
  const Returns returns = collect_returns(scans);
  out.points = static_cast<std::int64_t>(returns.p.size());
  if (out.points < options.min_points)
    throw SensorInferenceError("sensor inference: too few scans: " + std::to_string(out.points) +
                               " finite returns, at least " + std::to_string(options.min_points) + " are needed");
  std::vector<Plane> planes;
  {
    std::vector<std::vector<Eigen::Vector3d>> by_scan(scans.size());
    for (std::size_t i = 0; i < returns.p.size(); ++i) by_scan[static_cast<std::size_t>(returns.scan[i])].push_back(returns.p[i]);
    for (std::size_t s = 0; s < scans.size(); ++s) planes.push_back(fit_ground(by_scan[s], s));
  }

  // 2. Pose: the ground ring and the height profile, then Gauss-Newton with the beams found there.
  const std::vector<Eigen::Vector3d> refine_sample = every_kth(returns.p, options.refine_points);
  Pose pose = initial_pose(returns, planes, every_kth(returns.p, options.pose_points), options);
  std::vector<double> incl = medians(beam_clusters(elevations_seen(pose, refine_sample), nullptr));
  Refinement fit = refine_pose(pose, incl, refine_sample);
  incl = medians(beam_clusters(elevations_seen(pose, refine_sample), nullptr));
  fit = refine_pose(pose, incl, refine_sample);

  // 3. Beams, from every return.
  const View view(pose);
  std::vector<double> all_elevations;
  all_elevations.reserve(returns.p.size());
  for (const auto& p : returns.p) {
    const Eigen::Vector3d q = view.sensor(p);
    if (q.squaredNorm() >= kNearestReturn * kNearestReturn) all_elevations.push_back(elevation_of(q));
  }
  const std::vector<Cluster> clusters = beam_clusters(all_elevations, &out.evidence);
  incl = medians(clusters);
  for (const Cluster& c : clusters) out.beams.push_back({c.median, c.points, std::max(c.spread, 1e-7)});

  // Confidences of the beams and their inclinations.
  std::int64_t core = 0;
  for (double e : all_elevations) {
    const std::size_t b = nearest_beam(incl, e);
    core += std::abs(e - incl[b]) <= 3 * out.beams[b].spread + 0.005 * kDeg;
  }
  double worst_overlap = 0, smallest_gap = 1e9, worst_se = 0;
  for (std::size_t b = 0; b < out.beams.size(); ++b) {
    worst_se = std::max(worst_se, 1.2533 * out.beams[b].spread / std::sqrt(static_cast<double>(out.beams[b].points)));
    if (b + 1 == out.beams.size()) continue;
    const double gap = incl[b] - incl[b + 1];
    smallest_gap = std::min(smallest_gap, gap);
    const double s = std::max(out.beams[b].spread, out.beams[b + 1].spread);
    worst_overlap = std::max(worst_overlap, 2 * normal_tail(gap / (2 * s)));
  }
  out.confidence.beams =
      std::clamp(static_cast<double>(core) / static_cast<double>(all_elevations.size()) * (1 - worst_overlap), 0.0, 1.0);
  out.confidence.inclinations = std::clamp(1 - 3 * worst_se / (smallest_gap / 4), 0.0, 1.0);
  const double mount_error = std::max({3 * fit.pose_se[2] / 0.05, 3 * fit.pose_se[3] / (0.1 * kDeg),
                                       3 * fit.pose_se[4] / (0.1 * kDeg)});
  out.confidence.mount = std::clamp(1 - mount_error, 0.0, 1.0);

  // 4. Columns, from each beam's returns beyond 5 m (their azimuths are the least sensitive to
  // the origin), one track per (scan, beam).
  std::map<std::pair<int, std::size_t>, BeamTrack> by_track;
  std::vector<double> ranges;
  ranges.reserve(returns.p.size());
  for (std::size_t i = 0; i < returns.p.size(); ++i) {
    const Eigen::Vector3d q = view.sensor(returns.p[i]);
    const double r = q.norm();
    ranges.push_back(r);
    if (std::hypot(q.x(), q.y()) < 5.0) continue;
    const double e = elevation_of(q);
    const std::size_t b = nearest_beam(incl, e);
    if (std::abs(e - incl[b]) > 3 * out.beams[b].spread + 0.005 * kDeg) continue;
    BeamTrack& t = by_track[{returns.scan[i], b}];
    t.azimuth.push_back(std::atan2(q.y(), q.x()));
    t.range.push_back(static_cast<float>(r));
  }
  std::vector<BeamTrack> tracks;
  for (auto& [key, t] : by_track) tracks.push_back(std::move(t));
  const ColumnEstimate columns = estimate_columns(tracks, out.evidence);
  out.confidence.columns = columns.confidence;
  const auto [dropout, cells] = measure_dropout(tracks, columns);
  out.dropout_cells = cells;
  const double dropout_se = std::sqrt(dropout * (1 - dropout) / std::max<double>(1.0, static_cast<double>(cells)));
  out.confidence.dropout = cells ? std::clamp(1 - dropout_se / std::max(dropout, 0.001), 0.0, 1.0) : 0.0;

  // 5. Range limits.
  out.observed_min_range = *std::min_element(ranges.begin(), ranges.end());
  out.observed_max_range = *std::max_element(ranges.begin(), ranges.end());
  {
    const double m = out.observed_max_range;
    double last = 0, before = 0;
    for (double r : ranges) {
      if (r >= 0.97 * m) last += 1;
      else if (r >= 0.85 * m) before += 1;
    }
    out.confidence.max_range = before > 0 ? std::clamp((last / 0.03) / (before / 0.12), 0.0, 1.0) : 0.0;
  }

  // 6. Sweep rate from the time channel.
  double sweep_hz = 10.0;
  if (!returns.time.empty()) {
    std::vector<float> lo(scans.size(), 1e30f), hi(scans.size(), -1e30f);
    for (std::size_t i = 0; i < returns.time.size(); ++i) {
      lo[static_cast<std::size_t>(returns.scan[i])] = std::min(lo[static_cast<std::size_t>(returns.scan[i])], returns.time[i]);
      hi[static_cast<std::size_t>(returns.scan[i])] = std::max(hi[static_cast<std::size_t>(returns.scan[i])], returns.time[i]);
    }
    double span = 0;
    for (std::size_t s = 0; s < scans.size(); ++s) span = std::max(span, static_cast<double>(hi[s] - lo[s]));
    if (span > 0) {
      sweep_hz = (columns.columns - 1.0) / (columns.columns * span);
      out.confidence.sweep_hz = 1.0;
    }
  }

  // The model.
  SensorModel& m = out.model;
  m.name = options.name;
  m.origin = "<inferred from " + std::to_string(scans.size()) + " scans>";
  m.inclinations = incl;
  m.columns = columns.columns;
  m.sweep_hz = sweep_hz;
  // The mount: for vehicle-frame scans (Waymo) the pose itself, its z over the vehicle frame's
  // ground; for sensor-frame scans the pose against the mean ground plane (x, y unknown: 0).
  // The height is the median over the innermost ground ring (the road next to the sensor, not
  // the planes, which kerbs and slopes bias).
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  for (const Plane& p : planes) mean_normal += p.n;
  mean_normal.normalize();
  std::vector<double> heights;
  for (const auto& p : inner_ring(returns, planes, pose.origin().head<2>())) heights.push_back(mean_normal.dot(pose.origin() - p));
  const double height = median_of(heights);
  out.ground_normal = mean_normal;
  out.ground_offset = height - mean_normal.dot(pose.origin());
  const bool vehicle_frame =
      std::all_of(scans.begin(), scans.end(), [](const Frame& f) { return f.dataset == DatasetKind::kWaymo; });
  m.mount = Eigen::Isometry3d::Identity();
  if (vehicle_frame) {
    m.mount.linear() = pose.rotation();
    m.mount.translation() = pose.origin() - Eigen::Vector3d(0, 0, ground_shift_z(DatasetKind::kWaymo));
  } else {
    m.mount.linear() =
        Eigen::Quaterniond::FromTwoVectors(mean_normal, Eigen::Vector3d::UnitZ()).toRotationMatrix() * pose.rotation();
    m.mount.translation() = Eigen::Vector3d(0, 0, height);
  }
  m.min_range = std::max(0.0, std::floor(out.observed_min_range * 100) / 100);
  m.max_range = std::max(m.min_range + 0.01, std::ceil(out.observed_max_range * 100) / 100);
  m.range_noise_sigma = 0.02;
  m.dropout_probability = std::clamp(dropout, 0.0, 0.99);
  m.beam_divergence = 3e-3;
  float max_intensity = 0;
  bool integral = true;
  for (float v : returns.intensity) {
    max_intensity = std::max(max_intensity, v);
    integral = integral && v == std::round(v);
  }
  if (integral && max_intensity > 1.0f && max_intensity <= 255.0f) {
    m.intensity.scale_kind = IntensityScale::kByte;
    m.intensity.scale = 100.0;
  } else if (max_intensity <= 1.0f) {
    m.intensity.scale_kind = IntensityScale::kUnit;
  } else {
    m.intensity.scale_kind = IntensityScale::kRaw;
  }
  out.sensor_to_scan.linear() = pose.rotation();
  out.sensor_to_scan.translation() = pose.origin();

  // The ring channel, to validate.
  if (!returns.ring.empty()) {
    RingCheck check;
    std::vector<std::map<int, std::int64_t>> rings_of_beam(incl.size());
    std::map<int, std::vector<double>> elevations_of_ring;
    std::int64_t assigned = 0;
    std::vector<std::size_t> beam_of(returns.p.size(), incl.size());
    for (std::size_t i = 0; i < returns.p.size(); ++i) {
      const Eigen::Vector3d q = view.sensor(returns.p[i]);
      if (q.squaredNorm() < kNearestReturn * kNearestReturn) continue;
      const double e = elevation_of(q);
      const std::size_t b = nearest_beam(incl, e);
      beam_of[i] = b;
      ++rings_of_beam[b][returns.ring[i]];
      elevations_of_ring[returns.ring[i]].push_back(e);
      ++assigned;
    }
    check.distinct_rings = static_cast<int>(elevations_of_ring.size());
    std::vector<int> majority(incl.size(), -1);
    std::int64_t agree = 0;
    for (std::size_t b = 0; b < incl.size(); ++b) {
      std::int64_t best = 0;
      for (const auto& [ring, count] : rings_of_beam[b])
        if (count > best) {
          best = count;
          majority[b] = ring;
        }
      agree += best;
    }
    check.agreement = assigned ? static_cast<double>(agree) / static_cast<double>(assigned) : 0.0;
    check.ordered = true;
    for (std::size_t b = 1; b < majority.size(); ++b) check.ordered = check.ordered && majority[b] > majority[b - 1];
    for (std::size_t b = 0; b < majority.size(); ++b) {
      auto it = elevations_of_ring.find(majority[b]);
      if (it == elevations_of_ring.end()) continue;
      check.max_inclination_error = std::max(check.max_inclination_error, std::abs(median_of(it->second) - incl[b]));
    }
    out.ring = check;
  }

  spdlog::debug("sensor inference: {} beams, {} columns, origin ({:.3f}, {:.3f}, {:.3f}), roll {:.3f} pitch {:.3f} deg",
                m.beams(), m.columns, pose.v[0], pose.v[1], pose.v[2], pose.v[3] / kDeg, pose.v[4] / kDeg);
  return out;
}

}  // namespace toda::data
