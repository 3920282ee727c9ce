// Scan fidelity: how closely one LiDAR scan of a scene resembles a reference
// scan of the same scene. The synthetic benchmark uses it to measure LiDAR
// distribution matching: a source-sensor scan converted to the target sensor
// is compared with the target sensor's own scan of that scene (see
// tests/augment/ldm_fidelity_test.cpp and bench/augment/ldm_fidelity_bench.cpp).
//
// Three views of a scan, each a pure function of the points:
//   - per-ring point counts (how many points each beam returned);
//   - the range histogram (points per bin of distance from the sensor);
//   - the point set itself, compared by the symmetric Chamfer distance.
// Histogram distances come in two kinds: relative_l1 compares counts (a scan
// with twice the reference's points is far from it even with the same
// shape), total_variation compares the normalised shapes only.
//
// Guarantees: chamfer_distance is exact (a k-d tree, no approximation) and
// independent of point order; every function validates its input and throws
// std::invalid_argument naming what failed (a missing or out-of-range ring, a
// non-finite coordinate, an empty cloud, histograms of unequal length, a
// reference without counts).
#pragma once

#include <Eigen/Core>

#include <vector>

#include "augment/data/point_cloud.h"

namespace toda::data::synth {

// h[r] = number of points with ring r, for r in [0, rings). Requires the ring
// channel and every ring inside [0, rings).
std::vector<double> ring_histogram(const PointCloud& points, int rings);

// h[k] = number of points whose distance from `origin` lies in
// [k * bin_m, (k + 1) * bin_m); the last bin also takes everything beyond.
std::vector<double> range_histogram(const PointMatrix& points, const Eigen::Vector3d& origin, double bin_m,
                                    int bins);

// sum_i |candidate_i - reference_i| / sum_i reference_i: the count mismatch
// relative to the reference's total (0 for equal histograms).
double relative_l1(const std::vector<double>& candidate, const std::vector<double>& reference);

// 0.5 * sum_i |a_i / sum(a) - b_i / sum(b)|: the total-variation distance of
// the two normalised histograms, in [0, 1].
double total_variation(const std::vector<double>& a, const std::vector<double>& b);

// Mean nearest-neighbour distances (metres, xyz only): forward over the
// points of a (to their nearest point of b), backward over b (to a).
struct ChamferDistance {
  double forward = 0;
  double backward = 0;
  double symmetric() const { return forward + backward; }
};
ChamferDistance chamfer_distance(const PointMatrix& a, const PointMatrix& b);

// Per point of `from`, the distance to its nearest point of `to` (metres);
// `to` must not be empty.
std::vector<double> nearest_distances(const PointMatrix& from, const PointMatrix& to);

// The three views of `candidate` against `reference`.
struct ScanFidelity {
  double ring_l1 = 0;       // relative_l1 of ring_histogram
  double range_l1 = 0;      // relative_l1 of range_histogram
  double range_tv = 0;      // total_variation of range_histogram
  ChamferDistance chamfer;
};

struct ScanFidelityOptions {
  int rings = 0;                                    // ring bins (the reference sensor's beams)
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // the sensor's origin in the points' frame
  double range_bin_m = 1.0;
  int range_bins = 80;
};

// Both clouds need the ring channel, in the same beam table.
ScanFidelity compare_scans(const PointCloud& candidate, const PointCloud& reference,
                           const ScanFidelityOptions& options);

}  // namespace toda::data::synth
