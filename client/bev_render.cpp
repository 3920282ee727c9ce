#include "client/bev_render.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "augment/data/geometry.h"

namespace toda::client {

namespace {

Rgb lerp(Rgb a, Rgb b, double t) {
  auto mix = [t](std::uint8_t x, std::uint8_t y) {
    return static_cast<std::uint8_t>(std::lround(x + t * (static_cast<double>(y) - x)));
  };
  return {mix(a.r, b.r), mix(a.g, b.g), mix(a.b, b.b)};
}

// A line of `width` pixels from a to b (pixel coordinates), clipped.
void draw_line(RgbImage& image, Eigen::Vector2d a, Eigen::Vector2d b, Rgb color, int width) {
  const double length = (b - a).norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(length * 2)));
  const int lo = -(width - 1) / 2, hi = width / 2;
  for (int s = 0; s <= steps; ++s) {
    const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(s) / steps);
    const int x = static_cast<int>(std::floor(p.x())), y = static_cast<int>(std::floor(p.y()));
    for (int dy = lo; dy <= hi; ++dy)
      for (int dx = lo; dx <= hi; ++dx) image.set(x + dx, y + dy, color);
  }
}

float percentile_99(const toda::data::PointMatrix& xyzi) {
  std::vector<float> v(static_cast<std::size_t>(xyzi.rows()));
  for (Eigen::Index i = 0; i < xyzi.rows(); ++i) v[static_cast<std::size_t>(i)] = xyzi(i, 3);
  if (v.empty()) return 1.f;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(0.99 * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k] > 0 ? v[k] : 1.f;
}

}  // namespace

PointColoring parse_point_coloring(const std::string& name) {
  if (name == "intensity") return PointColoring::kIntensity;
  if (name == "height") return PointColoring::kHeight;
  if (name == "origin") return PointColoring::kOrigin;
  throw std::invalid_argument("unknown colouring '" + name + "' (expected intensity, height or origin)");
}

Rgb background_color() { return {14, 17, 22}; }
Rgb sector_tint() { return {40, 64, 96}; }

Rgb origin_color(augment::Origin origin) {
  switch (origin) {
    case augment::Origin::kSource: return {255, 150, 50};   // orange
    case augment::Origin::kTarget: return {70, 190, 255};   // sky blue
    case augment::Origin::kPasted: return {240, 90, 220};   // magenta
    case augment::Origin::kAdded: return {250, 235, 70};    // yellow
  }
  return {255, 255, 255};
}

Rgb ramp_color(double t) {
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
  static const Rgb stops[] = {{40, 70, 200}, {40, 190, 200}, {120, 220, 80}, {250, 220, 50}, {240, 60, 40}};
  const double u = t * 4;
  const int i = std::min(3, static_cast<int>(u));
  return lerp(stops[i], stops[i + 1], u - i);
}

Eigen::Vector2d bev_pixel(const BevRenderOptions& o, double x, double y) {
  const double mpp = 2 * o.half_extent / o.size;
  return {(o.half_extent - (y - o.centre.y())) / mpp, (o.half_extent - (x - o.centre.x())) / mpp};
}

RgbImage render_bev(const augment::Sample& sample, const BevRenderOptions& o) {
  if (o.size < 16 || o.size > 8192) throw std::invalid_argument("render_bev: size " + std::to_string(o.size) + " is not in 16..8192");
  if (!(o.half_extent > 0) || !std::isfinite(o.half_extent))
    throw std::invalid_argument("render_bev: half extent must be a positive number of metres");
  const auto& frame = sample.frame;
  const auto& xyzi = frame.points.xyzi;
  if (o.coloring == PointColoring::kOrigin && static_cast<std::int64_t>(sample.point_origin.size()) != frame.points.size())
    throw std::invalid_argument("render_bev: origin colouring needs one origin per point (" +
                                std::to_string(sample.point_origin.size()) + " for " +
                                std::to_string(frame.points.size()) + " points)");
  RgbImage image(o.size, o.size, background_color());
  const double mpp = 2 * o.half_extent / o.size;
  auto world_of = [&](double col, double row) {  // pixel centre -> world (x, y)
    return Eigen::Vector2d(o.centre.x() + o.half_extent - (row + 0.5) * mpp,
                           o.centre.y() + o.half_extent - (col + 0.5) * mpp);
  };

  if (!o.sectors.empty()) {
    const augment::SectorLookup lookup(o.sectors);
    for (int row = 0; row < o.size; ++row)
      for (int col = 0; col < o.size; ++col) {
        const Eigen::Vector2d w = world_of(col, row);
        if (lookup.index_of(w.x(), w.y()) >= 0) image.blend(col, row, sector_tint(), 0.55);
      }
    const Eigen::Vector2d origin_px = bev_pixel(o, 0, 0);
    const double reach = 4 * o.half_extent;
    for (const auto& s : o.sectors)
      for (double a : {s.start, s.start + s.width}) {
        const Eigen::Vector2d end = bev_pixel(o, reach * std::cos(a), reach * std::sin(a));
        draw_line(image, origin_px, end, {110, 140, 180}, 1);
      }
  }

  if (o.ring_spacing > 0) {
    const Eigen::Vector2d c = bev_pixel(o, 0, 0);
    const double max_r = std::hypot(std::abs(o.centre.x()) + o.half_extent, std::abs(o.centre.y()) + o.half_extent);
    for (double r = o.ring_spacing; r <= max_r; r += o.ring_spacing) {
      const double rp = r / mpp;
      const int steps = std::max(64, static_cast<int>(2 * M_PI * rp));
      for (int k = 0; k < steps; ++k) {
        const double a = 2 * M_PI * k / steps;
        image.blend(static_cast<int>(std::floor(c.x() + rp * std::cos(a))),
                    static_cast<int>(std::floor(c.y() + rp * std::sin(a))), {90, 96, 110}, 0.5);
      }
    }
  }

  const float full_scale = o.coloring == PointColoring::kIntensity ? percentile_99(xyzi) : 1.f;
  const double height_span = std::max(1e-6, o.height_max - o.height_min);
  for (Eigen::Index i = 0; i < xyzi.rows(); ++i) {
    const Eigen::Vector2d p = bev_pixel(o, xyzi(i, 0), xyzi(i, 1));
    if (!(p.x() >= 0 && p.y() >= 0 && p.x() < o.size && p.y() < o.size)) continue;
    Rgb color;
    switch (o.coloring) {
      case PointColoring::kIntensity: color = ramp_color(xyzi(i, 3) / full_scale); break;
      case PointColoring::kHeight: color = ramp_color((xyzi(i, 2) - o.height_min) / height_span); break;
      case PointColoring::kOrigin: color = origin_color(sample.point_origin[static_cast<std::size_t>(i)]); break;
    }
    image.set(static_cast<int>(p.x()), static_cast<int>(p.y()), color);
  }

  if (o.draw_boxes) {
    for (std::size_t b = 0; b < frame.boxes.size(); ++b) {
      const auto& box = frame.boxes[b];
      const Rgb color = b < sample.box_origin.size() ? origin_color(sample.box_origin[b]) : Rgb{230, 230, 230};
      const toda::data::BevCorners c = toda::data::bev_corners(box);
      for (int k = 0; k < 4; ++k) {
        const int n = (k + 1) % 4;
        draw_line(image, bev_pixel(o, c(k, 0), c(k, 1)), bev_pixel(o, c(n, 0), c(n, 1)), color, 2);
      }
      // Heading tick: centre to the middle of the front face (corners 0 and 3).
      const Eigen::Vector2d front = 0.5 * (c.row(0) + c.row(3)).transpose();
      draw_line(image, bev_pixel(o, box.center.x(), box.center.y()), bev_pixel(o, front.x(), front.y()), color, 1);
    }
  }
  return image;
}

}  // namespace toda::client
