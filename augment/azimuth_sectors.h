// Azimuth sectors: arcs of the horizon that TargetMix fills with target-domain
// content, and the random draw of K non-overlapping sectors.
//
// Conventions:
//   - The azimuth of a point or box corner (x, y) is atan2(y, x) in [-pi, pi):
//     counter-clockwise from +x seen from above. (The reference implementation
//     uses -atan2(y, x), a mirror image; since sector starts are uniform on the
//     circle, the distribution of mixed scans is the same. All that matters is
//     that points and box corners use one convention, and everything here does.)
//   - A sector is the half-open arc [start, start + width) on the circle, with
//     start in [-pi, pi) and width in (0, 2 pi]. It may wrap past pi; split()
//     gives the one or two plain intervals of [-pi, pi) it covers.
//
// Guarantees: draw_sectors never returns two overlapping sectors, wrap-around
// included (the reference checks only the unwrapped part). Draws use
// uniform01 only, so a seed gives the same sectors on every platform.
#pragma once

#include <cmath>
#include <utility>
#include <vector>

#include "augment/sample_seed.h"

namespace toda::augment {

// atan2(y, x) mapped into [-pi, pi) (atan2 may return +pi).
double point_azimuth(double x, double y);
// Any angle wrapped into [-pi, pi).
double wrap_azimuth(double radians);

// A pseudo-angle of the direction (x, y): a value in [0, 4) that grows
// strictly with the azimuth measured counter-clockwise from +x in [0, 2 pi)
// (0 at +x, 1 at +y, 2 at -x, 3 at -y), from one division and no libm; (0, 0)
// gives 0. Fast paths bin it and confirm, or fall back to atan2, wherever
// rounding could matter. azimuth_of_diamond inverts it (through atan2).
inline double diamond_angle(double x, double y) {
  if (y >= 0) return x >= 0 ? (x + y > 0 ? y / (x + y) : 0.0) : 1.0 - x / (y - x);
  return x < 0 ? 2.0 - y / (-x - y) : 3.0 + x / (x - y);
}
// The azimuth in [0, 2 pi) of the direction whose diamond angle is d in [0, 4).
double azimuth_of_diamond(double d);
// Any angle wrapped into [0, 2 pi).
double wrap_positive(double radians);

struct AzimuthSector {
  double start = 0;  // [-pi, pi)
  double width = 0;  // (0, 2 pi]

  // True when `azimuth` (any real angle) lies in [start, start + width) on the circle.
  bool contains(double azimuth) const;
  // True when the arc runs past +pi (and so covers part of [-pi, ...)).
  bool wraps() const;
  // The one or two intervals [lo, hi) of [-pi, pi) the sector covers: the
  // part from `start`, then (when it wraps) the remainder from -pi.
  std::vector<std::pair<double, double>> split() const;
};

// Fast point-in-sectors lookup for whole scans. index_of(x, y) equals the
// index of the first sector s with s.contains(point_azimuth(x, y)), or -1:
// points clearly away from every boundary are decided by cross-product
// signs (no atan2); those within ~1e-9 rad of a boundary, and the origin,
// take the exact atan2 path, so the answer is the same as the slow one.
class SectorLookup {
 public:
  explicit SectorLookup(std::vector<AzimuthSector> sectors);
  int index_of(double x, double y) const;
  const std::vector<AzimuthSector>& sectors() const { return sectors_; }

 private:
  struct Edges {
    double sx, sy, ex, ey;  // unit vectors of the start and end directions
  };
  std::vector<AzimuthSector> sectors_;
  std::vector<Edges> edges_;
};

// True when the two arcs share a set of positive measure (touching ends do
// not overlap). Handles wrap-around.
bool sectors_overlap(const AzimuthSector& a, const AzimuthSector& b);

// The measure (radians) of the union of the sectors, at most 2 pi.
double sector_coverage(const std::vector<AzimuthSector>& sectors);

// Draws up to `count` sectors of `width`: each start ~ U(-pi, pi), redrawn
// when it overlaps an accepted sector, at most `max_tries` draws per sector
// (as the reference). A sector that finds no free place within its tries is
// left out, so fewer than `count` may come back when count * width nears
// 2 pi. Sectors come back in draw order.
std::vector<AzimuthSector> draw_sectors(int count, double width, SampleRng& rng, int max_tries = 100);

}  // namespace toda::augment
