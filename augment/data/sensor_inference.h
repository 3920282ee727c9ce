// Sensor inference: a spinning LiDAR's SensorModel estimated from its
// unlabelled scans alone (`toda sensor infer`), for targets whose datasheet
// is missing, approximate or wrong (uneven beams, a pitched mount, firmware
// that changed the column count).
//
// No ring channel is used to infer; where the scans carry one it only
// validates the result (RingCheck). The method works in the scans' own
// coordinates (the sensor frame for KITTI and nuScenes, the vehicle frame for
// Waymo, as the readers return them):
//   1. Ground: per scan, a RANSAC plane through the lowest return of each
//      1 m cell 2 to 20 m out, refined by least squares.
//   2. Sensor pose: origin (x, y, z) and tilt (roll, pitch). The nearest
//      ground return in each 1 deg sector around the sensor lies on the
//      lowest beam's ring, so all of them share one elevation seen from the
//      true pose: a trimmed Gauss-Newton fit gives x, y and the tilt for a
//      given origin height. The height (which the ring alone cannot tell
//      from the ring's inclination) is the one, in 5 cm then 1 cm steps
//      over search_height_m, whose pose makes the elevations of all returns
//      sharpest: the energy of the linearly binned elevation histogram
//      (0.02 deg bins) above its Gaussian-smoothed self (sigma 4 bins). A
//      coordinate search of that sharpness polishes the pose, then
//      Gauss-Newton on every sampled return assigned to its nearest beam
//      solves for the pose and all beam inclinations at once.
//   3. Beams: the clusters of the elevation histogram (0.01 deg bins; a
//      cluster is a run of bins holding points, gaps of one bin bridged);
//      each beam's inclination is the median elevation of its returns.
//   4. Columns: per beam and scan, the mode of the azimuth steps between
//      neighbouring returns gives a first count; the count is then the
//      integer C within 2.5 % of it whose comb exp(i C azimuth) aligns the
//      returns best (mean resultant length over beams and scans).
//   5. Range limits: the nearest and farthest return from the sensor
//      origin. Dropout: among (beam, column) cells whose two azimuth
//      neighbours returned at ranges within 3 % + 5 cm of each other (a
//      continuous surface), the fraction that returned nothing. It counts
//      every missed return of such cells (random dropout and a weak
//      receiver alike).
//   6. Sweep rate from the time channel when the scans have one (the span
//      of one sweep's point times), else 10 Hz with confidence 0.
// Not inferred (written as the defaults below, documented as such): range
// noise (0.02 m), beam divergence (3 mrad), intensity calibration other
// than its scale kind, and mount yaw (the elevations do not see it: 0). The
// mount of vehicle-frame scans is the pose itself; sensor-frame scans carry
// no vehicle reference, so their mount is the tilt against the mean ground
// plane and the median height over the innermost ground ring, x = y = 0.
//
// Confidences are each in [0, 1] and mean (docs/sensor_inference.md):
//   beams        (share of returns within 3 sigma of their beam) x
//                (1 - the worst overlap of two neighbouring beams' Gaussians);
//   inclinations 1 - (largest 3-sigma standard error of a beam's median) /
//                (a quarter of the smallest beam spacing);
//   mount        1 - (3-sigma error of the height / 5 cm, or of roll or
//                pitch / 0.1 deg, whichever is worst), from the
//                Gauss-Newton covariance;
//   columns      the best comb's mean resultant length minus the best
//                other count's in the window;
//   max_range    the density of returns in the last 3 % of the range over
//                that in the 12 % before it, at most 1 (a hard cut at the
//                sensor's limit gives ~1; a fading tail, far less);
//   dropout      1 - its binomial standard error / max(rate, 0.001);
//   sweep_hz     1 with a time channel, 0 without.
//
// Failures throw SensorInferenceError naming what was missing: fewer than
// min_points usable returns ("too few scans"), a scan without a ground
// plane, no ground ring (the lowest beam must reach the ground within 40
// m), an elevation histogram without separate beams or with fewer than 2 (a
// solid-state or non-repetitive scanning LiDAR, or points that are not one
// sensor's), or too few neighbouring returns to measure the azimuth step.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "augment/data/dataset.h"
#include "augment/data/frame.h"
#include "augment/data/sensor_model.h"

namespace toda::data {

class SensorInferenceError : public DatasetError {
 public:
  using DatasetError::DatasetError;
};

struct SensorInferenceOptions {
  std::string name = "inferred";
  std::int64_t min_points = 20000;     // usable returns below this: "too few scans"
  std::int64_t pose_points = 30000;    // returns sampled for the pose grid searches
  std::int64_t refine_points = 100000;  // returns sampled for Gauss-Newton
  double search_height_m[2] = {0.3, 4.0};  // the origin searched this high over the ground
};

struct InferredBeam {
  double inclination = 0;  // radians, sensor frame
  std::int64_t points = 0;
  double spread = 0;       // robust standard deviation of its returns' elevations (1.4826 MAD), radians
};

struct InferenceConfidence {
  double beams = 0, inclinations = 0, mount = 0, columns = 0, max_range = 0, dropout = 0, sweep_hz = 0;
};

// The ring channel against the inferred beams (present only when every scan has one).
struct RingCheck {
  int distinct_rings = 0;
  // Share of returns whose ring is their inferred beam's most common ring.
  double agreement = 0;
  // Whether the beams' most common rings are distinct and ordered as the beams.
  bool ordered = false;
  // Largest |median elevation of a ring's returns - its beam's inclination|, radians.
  double max_inclination_error = 0;
};

// What the estimate rests on, for the evidence picture.
struct InferenceEvidence {
  double elevation_min = 0, elevation_bin = 0;   // radians
  std::vector<double> elevation_counts;          // returns per elevation bin (sensor frame)
  double step_bin = 0;                           // radians
  std::vector<double> azimuth_step_counts;       // azimuth steps between neighbouring returns of a beam
  std::vector<std::pair<int, double>> comb;      // (columns, mean resultant length) over the search window
};

struct SensorInference {
  SensorModel model;                 // validated: parse_sensor_model accepts sensor_model_yaml(model)
  std::vector<InferredBeam> beams;   // top beam first, as model.inclinations
  Eigen::Isometry3d sensor_to_scan = Eigen::Isometry3d::Identity();  // the sensor in the scans' coordinates
  Eigen::Vector3d ground_normal = Eigen::Vector3d::UnitZ();           // in the scans' coordinates
  double ground_offset = 0;          // the plane n . p + offset = 0
  double observed_min_range = 0, observed_max_range = 0;
  std::int64_t dropout_cells = 0;    // cells the dropout rate was measured on
  InferenceConfidence confidence;
  std::optional<RingCheck> ring;
  InferenceEvidence evidence;
  int scans = 0;
  std::int64_t points = 0;           // usable returns
};

// Estimates the sensor behind `scans` (one sensor, any dataset format).
// Throws SensorInferenceError (see above).
SensorInference infer_sensor(const std::vector<Frame>& scans, const SensorInferenceOptions& options = {});

}  // namespace toda::data
