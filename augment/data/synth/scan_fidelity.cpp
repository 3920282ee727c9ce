#include "augment/data/synth/scan_fidelity.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace toda::data::synth {

namespace {

void require_finite(const PointMatrix& points, const char* what) {
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    if (!points.row(i).head<3>().allFinite())
      throw std::invalid_argument(std::string(what) + ": point " + std::to_string(i) +
                                  " has a non-finite coordinate");
}

double total(const std::vector<double>& h) { return std::accumulate(h.begin(), h.end(), 0.0); }

void require_same_length(const std::vector<double>& a, const std::vector<double>& b, const char* what) {
  if (a.size() != b.size())
    throw std::invalid_argument(std::string(what) + ": histograms have " + std::to_string(a.size()) + " and " +
                                std::to_string(b.size()) + " bins");
  if (a.empty()) throw std::invalid_argument(std::string(what) + ": empty histograms");
}

// A static 3-d tree over float xyz for exact nearest-neighbour distances.
// Points are stored in tree order; each node splits its range at the median
// of its widest axis; leaves hold up to kLeaf points.
class KdTree {
 public:
  explicit KdTree(const PointMatrix& points) {
    const std::size_t n = static_cast<std::size_t>(points.rows());
    std::vector<std::uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0u);
    nodes_.reserve(2 * n / kLeaf + 2);
    build(points, order, 0, n);
    xyz_.resize(3 * n);
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) xyz_[3 * i + static_cast<std::size_t>(k)] = points(order[i], k);
  }

  // Squared distance from q to its nearest stored point.
  double nearest_squared(const double* q) const {
    double best = std::numeric_limits<double>::infinity();
    descend(0, q, &best);
    return best;
  }

 private:
  static constexpr std::size_t kLeaf = 8;
  struct Node {
    std::uint32_t lo, hi;  // point range [lo, hi)
    std::int32_t left = -1, right = -1;
    int axis = 0;
    double split = 0;
  };

  std::int32_t build(const PointMatrix& points, std::vector<std::uint32_t>& order, std::size_t lo, std::size_t hi) {
    const std::int32_t id = static_cast<std::int32_t>(nodes_.size());
    nodes_.push_back(Node{static_cast<std::uint32_t>(lo), static_cast<std::uint32_t>(hi)});
    if (hi - lo <= kLeaf) return id;
    float mn[3] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                   std::numeric_limits<float>::max()};
    float mx[3] = {-mn[0], -mn[1], -mn[2]};
    for (std::size_t i = lo; i < hi; ++i)
      for (int k = 0; k < 3; ++k) {
        mn[k] = std::min(mn[k], points(order[i], k));
        mx[k] = std::max(mx[k], points(order[i], k));
      }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (mx[k] - mn[k] > mx[axis] - mn[axis]) axis = k;
    const std::size_t mid = lo + (hi - lo) / 2;
    std::nth_element(order.begin() + static_cast<std::ptrdiff_t>(lo), order.begin() + static_cast<std::ptrdiff_t>(mid),
                     order.begin() + static_cast<std::ptrdiff_t>(hi), [&](std::uint32_t a, std::uint32_t b) {
                       return points(a, axis) < points(b, axis);
                     });
    const double split = points(order[mid], axis);
    const std::int32_t left = build(points, order, lo, mid);
    const std::int32_t right = build(points, order, mid, hi);
    Node& node = nodes_[static_cast<std::size_t>(id)];
    node.axis = axis;
    node.split = split;
    node.left = left;
    node.right = right;
    return id;
  }

  // Left holds coordinates <= split, right >= split along the axis.
  void descend(std::int32_t id, const double* q, double* best) const {
    const Node& node = nodes_[static_cast<std::size_t>(id)];
    if (node.left < 0) {
      for (std::uint32_t i = node.lo; i < node.hi; ++i) {
        const float* p = &xyz_[3 * static_cast<std::size_t>(i)];
        const double dx = q[0] - p[0], dy = q[1] - p[1], dz = q[2] - p[2];
        *best = std::min(*best, dx * dx + dy * dy + dz * dz);
      }
      return;
    }
    const double d = q[node.axis] - node.split;
    const std::int32_t near = d < 0 ? node.left : node.right;
    const std::int32_t far = d < 0 ? node.right : node.left;
    descend(near, q, best);
    if (d * d < *best) descend(far, q, best);
  }

  std::vector<Node> nodes_;
  std::vector<float> xyz_;
};

std::vector<double> nearest(const PointMatrix& from, const KdTree& to) {
  std::vector<double> d(static_cast<std::size_t>(from.rows()));
  for (Eigen::Index i = 0; i < from.rows(); ++i) {
    const double q[3] = {from(i, 0), from(i, 1), from(i, 2)};
    d[static_cast<std::size_t>(i)] = std::sqrt(to.nearest_squared(q));
  }
  return d;
}

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size()); }

}  // namespace

std::vector<double> ring_histogram(const PointCloud& points, int rings) {
  if (rings < 1) throw std::invalid_argument("ring_histogram: rings must be >= 1, got " + std::to_string(rings));
  if (!points.has_ring() && !points.empty())
    throw std::invalid_argument("ring_histogram: the scan has no ring channel");
  if (points.has_ring() && static_cast<std::int64_t>(points.ring.size()) != points.size())
    throw std::invalid_argument("ring_histogram: " + std::to_string(points.ring.size()) + " rings for " +
                                std::to_string(points.size()) + " points");
  std::vector<double> h(static_cast<std::size_t>(rings), 0.0);
  for (std::size_t i = 0; i < points.ring.size(); ++i) {
    const int r = points.ring[i];
    if (r < 0 || r >= rings)
      throw std::invalid_argument("ring_histogram: point " + std::to_string(i) + " has ring " + std::to_string(r) +
                                  " outside [0, " + std::to_string(rings) + ")");
    h[static_cast<std::size_t>(r)] += 1.0;
  }
  return h;
}

std::vector<double> range_histogram(const PointMatrix& points, const Eigen::Vector3d& origin, double bin_m,
                                    int bins) {
  if (!(bin_m > 0) || !std::isfinite(bin_m) || bins < 1)
    throw std::invalid_argument("range_histogram: needs a positive finite bin width and >= 1 bin, got " +
                                std::to_string(bin_m) + " m x " + std::to_string(bins));
  if (!origin.allFinite()) throw std::invalid_argument("range_histogram: non-finite origin");
  require_finite(points, "range_histogram");
  std::vector<double> h(static_cast<std::size_t>(bins), 0.0);
  const double inv = 1.0 / bin_m;
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    const double dx = points(i, 0) - origin.x(), dy = points(i, 1) - origin.y(), dz = points(i, 2) - origin.z();
    const double k = std::sqrt(dx * dx + dy * dy + dz * dz) * inv;
    h[static_cast<std::size_t>(std::min<double>(bins - 1, k))] += 1.0;
  }
  return h;
}

double relative_l1(const std::vector<double>& candidate, const std::vector<double>& reference) {
  require_same_length(candidate, reference, "relative_l1");
  const double ref = total(reference);
  if (!(ref > 0)) throw std::invalid_argument("relative_l1: the reference histogram has no counts");
  double s = 0;
  for (std::size_t i = 0; i < candidate.size(); ++i) s += std::abs(candidate[i] - reference[i]);
  return s / ref;
}

double total_variation(const std::vector<double>& a, const std::vector<double>& b) {
  require_same_length(a, b, "total_variation");
  const double sa = total(a), sb = total(b);
  if (!(sa > 0) || !(sb > 0)) throw std::invalid_argument("total_variation: a histogram has no counts");
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += std::abs(a[i] / sa - b[i] / sb);
  return 0.5 * s;
}

ChamferDistance chamfer_distance(const PointMatrix& a, const PointMatrix& b) {
  if (a.rows() == 0 || b.rows() == 0)
    throw std::invalid_argument("chamfer_distance: needs two non-empty clouds, got " + std::to_string(a.rows()) +
                                " and " + std::to_string(b.rows()) + " points");
  require_finite(a, "chamfer_distance (first cloud)");
  require_finite(b, "chamfer_distance (second cloud)");
  ChamferDistance d;
  d.forward = mean(nearest(a, KdTree(b)));
  d.backward = mean(nearest(b, KdTree(a)));
  return d;
}

std::vector<double> nearest_distances(const PointMatrix& from, const PointMatrix& to) {
  if (to.rows() == 0) throw std::invalid_argument("nearest_distances: the reference cloud is empty");
  require_finite(from, "nearest_distances (query cloud)");
  require_finite(to, "nearest_distances (reference cloud)");
  return nearest(from, KdTree(to));
}

ScanFidelity compare_scans(const PointCloud& candidate, const PointCloud& reference,
                           const ScanFidelityOptions& options) {
  ScanFidelity f;
  f.ring_l1 = relative_l1(ring_histogram(candidate, options.rings), ring_histogram(reference, options.rings));
  const auto rc = range_histogram(candidate.xyzi, options.origin, options.range_bin_m, options.range_bins);
  const auto rr = range_histogram(reference.xyzi, options.origin, options.range_bin_m, options.range_bins);
  f.range_l1 = relative_l1(rc, rr);
  f.range_tv = total_variation(rc, rr);
  f.chamfer = chamfer_distance(candidate.xyzi, reference.xyzi);
  return f;
}

}  // namespace toda::data::synth
