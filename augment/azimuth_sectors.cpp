#include "augment/azimuth_sectors.h"

#include <algorithm>
#include <cmath>
#include <utility>

namespace toda::augment {

namespace {
constexpr double kTwoPi = 2.0 * M_PI;
}  // namespace

double wrap_positive(double radians) {
  double r = std::fmod(radians, kTwoPi);
  if (r < 0) r += kTwoPi;
  if (r >= kTwoPi) r = 0;  // fmod of a tiny negative can round up to 2 pi
  return r;
}

double wrap_azimuth(double radians) {
  double r = wrap_positive(radians + M_PI) - M_PI;
  if (r >= M_PI) r = -M_PI;
  return r;
}

double point_azimuth(double x, double y) {
  const double a = std::atan2(y, x);
  return a >= M_PI ? -M_PI : a;
}

double azimuth_of_diamond(double d) {
  double x, y;
  if (d < 1) x = 1 - d, y = d;
  else if (d < 2) x = 1 - d, y = 2 - d;
  else if (d < 3) x = d - 3, y = 2 - d;
  else x = d - 3, y = d - 4;
  const double a = std::atan2(y, x);
  return a < 0 ? a + kTwoPi : a;
}

bool AzimuthSector::contains(double azimuth) const {
  return wrap_positive(azimuth - start) < width;
}

bool AzimuthSector::wraps() const { return start + width > M_PI; }

std::vector<std::pair<double, double>> AzimuthSector::split() const {
  if (!wraps()) return {{start, start + width}};
  return {{start, M_PI}, {-M_PI, start + width - kTwoPi}};
}

SectorLookup::SectorLookup(std::vector<AzimuthSector> sectors) : sectors_(std::move(sectors)) {
  for (const AzimuthSector& s : sectors_) {
    const double e = s.start + s.width;
    edges_.push_back({std::cos(s.start), std::sin(s.start), std::cos(e), std::sin(e)});
  }
}

int SectorLookup::index_of(double x, double y) const {
  constexpr double kMargin = 1e-9;  // radians; far above the rounding of cos, sin and atan2
  const double r = std::abs(x) + std::abs(y);  // >= the norm, so the margin test is conservative
  if (!(r > 0) || !std::isfinite(r)) {
    if (std::isnan(x) || std::isnan(y)) return -1;
    const double az = point_azimuth(x, y);
    for (std::size_t k = 0; k < sectors_.size(); ++k)
      if (sectors_[k].contains(az)) return static_cast<int>(k);
    return -1;
  }
  const double margin = kMargin * r;
  for (std::size_t k = 0; k < sectors_.size(); ++k) {
    const AzimuthSector& s = sectors_[k];
    if (s.width >= kTwoPi) return static_cast<int>(k);
    const Edges& g = edges_[k];
    const double after_start = g.sx * y - g.sy * x;  // r sin(az - start)
    const double before_end = x * g.ey - y * g.ex;   // r sin(end - az)
    bool inside;
    if (std::abs(after_start) <= margin || std::abs(before_end) <= margin) {
      inside = s.contains(point_azimuth(x, y));  // near a boundary: exact path
    } else if (s.width <= M_PI) {
      // Also away from the opposite rays when width == pi: both sines positive.
      inside = after_start > 0 && before_end > 0;
      if (s.width == M_PI) inside = after_start > 0;  // the half-plane left of the start ray
    } else {
      inside = !(after_start < 0 && before_end < 0);  // outside = inside the complement (< pi wide)
    }
    if (inside) return static_cast<int>(k);
  }
  return -1;
}

bool sectors_overlap(const AzimuthSector& a, const AzimuthSector& b) {
  // b's start lies strictly inside a, or a's start strictly inside b. Equal
  // starts overlap (both widths are positive).
  return wrap_positive(b.start - a.start) < a.width || wrap_positive(a.start - b.start) < b.width;
}

double sector_coverage(const std::vector<AzimuthSector>& sectors) {
  std::vector<std::pair<double, double>> parts;
  for (const AzimuthSector& s : sectors) {
    if (s.width >= kTwoPi) return kTwoPi;
    for (const auto& p : s.split()) parts.push_back(p);
  }
  std::sort(parts.begin(), parts.end());
  double total = 0;
  double lo = 0, hi = 0;
  bool open = false;
  for (const auto& [a, b] : parts) {
    if (!open || a > hi) {
      if (open) total += hi - lo;
      lo = a;
      hi = b;
      open = true;
    } else {
      hi = std::max(hi, b);
    }
  }
  if (open) total += hi - lo;
  return std::min(total, kTwoPi);
}

std::vector<AzimuthSector> draw_sectors(int count, double width, SampleRng& rng, int max_tries) {
  std::vector<AzimuthSector> accepted;
  if (count <= 0 || !(width > 0)) return accepted;
  width = std::min(width, kTwoPi);
  for (int k = 0; k < count; ++k) {
    for (int attempt = 0; attempt < max_tries; ++attempt) {
      AzimuthSector candidate{wrap_azimuth(-M_PI + kTwoPi * uniform01(rng)), width};
      const bool clash = std::any_of(accepted.begin(), accepted.end(),
                                     [&](const AzimuthSector& s) { return sectors_overlap(s, candidate); });
      if (!clash) {
        accepted.push_back(candidate);
        break;
      }
    }
  }
  return accepted;
}

}  // namespace toda::augment
