// LiDAR Distribution Matching (LDM): a scan taken with a source sensor,
// resampled to look as the target sensor would have seen it (fewer beams, the
// target's VFOV, the target's points per channel). TargetMix converts every
// source scan with it before mixing.
//
// Method (beam matching, the default):
//   1. Every point goes into the source range image. Its row is its ring
//      when the scan has one; otherwise the source beam whose inclination is
//      nearest the point's inclination, measured in the source sensor frame
//      (see frame_to_sensor_transform). Its column is
//      source.column_for_azimuth of its azimuth in that frame.
//   2. Rows: each target beam whose inclination lies inside the source VFOV
//      gets the nearest source row; a source row goes to one target beam at
//      most (the closer one wins; the other target beam stays empty). Target
//      beams outside the source VFOV get no row.
//   3. Columns: a source column is kept when it is the nearest source column
//      to some target column's azimuth.
//   4. Points in kept rows and kept columns survive with their ORIGINAL xyz,
//      intensity and time (no re-projection onto the target's exact angles:
//      the geometry the source measured is kept, only the sampling pattern
//      changes). Their ring becomes the target beam index.
// Ratio mode (the paper's plain version) keeps every k-th row (k derived from
// the beam-count and VFOV ratios, 4 for Waymo -> nuScenes) and every m-th
// column (the points-per-channel ratio, 2), starting at row/column 0; a
// kept row's ring is the target beam nearest its inclination.
//
// Beam inference compares the point's slope z / rho with the slopes of the
// mid-angles between source beams (no atan2): the nearest beam, ties to the
// upper one, as beam_index_for_inclination, up to rounding on a boundary.
// The column is that of atan2 in the source frame, found through a table of
// azimuth bins and confirmed by cross products with the column's edges
// (atan2 itself only within ~1e-9 rad of an edge), so it is exact.
//
// Range gate (optional, off by default): with apply_target_range, points
// whose distance from the source sensor's origin lies outside the target's
// [min_range, max_range] are dropped too, since the target sensor returns
// nothing there (KITTI's HDL-64E reaches 120 m, nuScenes' HDL-32E 70 m).
// Detectors crop far closer than either, so training is unaffected either
// way; fidelity measurements (bench/augment/ldm_fidelity_bench.cpp) turn it on.
//
// Boxes: num_points is recounted on the converted scan and boxes with fewer
// than min_points are dropped (default 1: the reference's empty-box filter,
// applied after conversion instead of before, as its notes ask).
//
// Mounting height: the unified frame already puts every domain's ground at
// one height, so by default z is untouched. shift_mount_height adds
// (target mount height - source mount height) to every z, for experiments
// that want the sensor origin, rather than the ground, aligned.
//
// Guarantees: the output's points are a subset of the input's, in input
// order; ring is always present and < target.beams(); the boxes' num_points
// equal the points inside them. A non-finite coordinate or a ring outside the
// source table throws toda::data::DatasetError naming the frame and the
// point index; no partial frame is returned.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <vector>

#include "augment/data/frame.h"
#include "augment/data/sensor_model.h"

namespace toda::augment {

enum class LdmMode { kBeamMatching, kRatio };

struct LdmOptions {
  LdmMode mode = LdmMode::kBeamMatching;
  // Ratio mode only; 0 derives them from the two sensor models.
  int row_ratio = 0;
  int column_ratio = 0;
  int min_points = 1;             // boxes with fewer points after conversion are dropped
  bool shift_mount_height = false;
  bool apply_target_range = false;  // also drop points outside the target's [min_range, max_range]
  // Maps the scan's coordinates to the source sensor's frame; when unset,
  // frame_to_sensor_transform(scan.dataset, source).
  std::optional<Eigen::Isometry3d> frame_to_sensor;
};

struct LdmStats {
  std::int64_t input_points = 0;
  std::int64_t output_points = 0;
  int kept_rows = 0;
  int kept_columns = 0;
  int dropped_boxes = 0;
};

// Where a dataset's points sit relative to the sensor. Waymo points are in
// the vehicle frame (origin on the ground): the inverse of source.mount.
// KITTI and nuScenes points are in the sensor frame, lifted by
// ground_shift_z at load: a translation by -ground_shift_z.
Eigen::Isometry3d frame_to_sensor_transform(toda::data::DatasetKind kind, const toda::data::SensorModel& source);

// Per target beam, the source row it takes in beam-matching mode, or -1.
std::vector<int> matched_source_rows(const toda::data::SensorModel& source, const toda::data::SensorModel& target);
// Per source column, whether beam-matching mode keeps it.
std::vector<bool> kept_source_columns(const toda::data::SensorModel& source, const toda::data::SensorModel& target);
// The ratio mode's (row, column) ratios derived from the sensors (each >= 1):
// round(source beams / target beams * target VFOV / source VFOV) and
// round(source columns / target columns).
std::pair<int, int> derived_ratios(const toda::data::SensorModel& source, const toda::data::SensorModel& target);

// The conversion. scan.sensor becomes target.name.
toda::data::Frame convert_to_target_sensor(const toda::data::Frame& scan, const toda::data::SensorModel& source,
                                           const toda::data::SensorModel& target, const LdmOptions& options = {},
                                           LdmStats* stats = nullptr);

}  // namespace toda::augment
