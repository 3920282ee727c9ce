// Bird's-eye-view pictures of a Sample: its points seen from above,
// coloured by intensity, by height or by origin (source / target / pasted /
// added), its boxes as rotated rectangles with a heading tick, and
// optionally TargetMix's azimuth sectors as tinted wedges.
//
// Picture convention: +x (forward) points up and +y (left) points left, as
// a driver sees the map; the picture is centred on `centre` and shows
// `half_extent` metres to each side. A world point (x, y) falls in the
// pixel (column, row) = floor(bev_pixel(x, y)), with
//   column = (half_extent - (y - centre.y)) / metres_per_pixel
//   row    = (half_extent - (x - centre.x)) / metres_per_pixel,
// metres_per_pixel = 2 half_extent / size. Points outside are clipped.
// Drawing order: background, sector wedges (tint over the background and
// their edge rays), range rings every `ring_spacing` metres, points (in
// order; later points cover earlier ones), boxes.
//
// Intensity colours use the scan's own 99th-percentile intensity as full
// scale (Waymo's raw intensity is unbounded), heights span [height_min,
// height_max]. The picture is a pure function of its inputs.
#pragma once

#include <Eigen/Core>

#include <vector>

#include "augment/azimuth_sectors.h"
#include "augment/pipeline_sample.h"
#include "client/png_image.h"

namespace toda::client {

enum class PointColoring { kIntensity, kHeight, kOrigin };
// "intensity", "height", "origin"; throws std::invalid_argument.
PointColoring parse_point_coloring(const std::string& name);

struct BevRenderOptions {
  int size = 800;                     // pixels per side (square picture)
  double half_extent = 54.0;          // metres shown on each side of the centre
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  PointColoring coloring = PointColoring::kIntensity;
  double height_min = -0.5, height_max = 3.0;  // metres (kHeight)
  bool draw_boxes = true;
  std::vector<augment::AzimuthSector> sectors;  // drawn when not empty
  double ring_spacing = 10.0;         // metres between range rings; 0 draws none
};

// The palette (also used by docs/architecture.md's legend).
Rgb background_color();
Rgb origin_color(augment::Origin origin);
Rgb sector_tint();
// A blue -> green -> yellow -> red ramp for t in [0, 1] (clamped).
Rgb ramp_color(double t);

// Continuous (column, row) of a world point; see above.
Eigen::Vector2d bev_pixel(const BevRenderOptions& options, double x, double y);

// Throws std::invalid_argument for a size outside 16..8192, a non-positive
// half extent, or origin colouring of a sample without point origins.
RgbImage render_bev(const augment::Sample& sample, const BevRenderOptions& options);

}  // namespace toda::client
