#include "client/bev_render.h"

#include <gtest/gtest.h>

#include <cmath>

namespace toda::client {
namespace {

using augment::Origin;

augment::Sample one_point_sample(double x, double y, float intensity = 1.f) {
  toda::data::Frame f;
  f.frame_id = "t";
  f.points.xyzi.resize(1, 4);
  f.points.xyzi.row(0) << static_cast<float>(x), static_cast<float>(y), 0.f, intensity;
  return augment::make_sample(f, Origin::kTarget);
}

BevRenderOptions plain(int size = 100, double half = 50) {
  BevRenderOptions o;
  o.size = size;
  o.half_extent = half;
  o.ring_spacing = 0;
  o.draw_boxes = false;
  return o;
}

int lit(const RgbImage& img) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += img.at(x, y) != background_color() ? 1 : 0;
  return n;
}

TEST(BevRender, ForwardIsUpAndLeftIsLeft) {
  // 100 px for 100 m: 1 m per pixel, sensor at pixel (50, 50).
  const auto o = plain();
  EXPECT_EQ(bev_pixel(o, 0, 0), Eigen::Vector2d(50, 50));
  EXPECT_EQ(bev_pixel(o, 10, 0), Eigen::Vector2d(50, 40));   // 10 m ahead: 10 rows up
  EXPECT_EQ(bev_pixel(o, 0, 20), Eigen::Vector2d(30, 50));   // 20 m left: 20 columns left
  EXPECT_EQ(bev_pixel(o, -49.5, -49.5), Eigen::Vector2d(99.5, 99.5));
  BevRenderOptions origin = o;
  origin.coloring = PointColoring::kOrigin;
  const RgbImage img = render_bev(one_point_sample(10.5, 20.5), origin);
  EXPECT_EQ(img.at(29, 39), origin_color(Origin::kTarget));
  EXPECT_EQ(lit(img), 1);
  // Outside the picture: nothing drawn.
  EXPECT_EQ(lit(render_bev(one_point_sample(60, 0), origin)), 0);
}

TEST(BevRender, IntensityAndHeightUseTheRamp) {
  const auto o = plain();
  EXPECT_EQ(render_bev(one_point_sample(0.5, 0.5, 7.f), o).at(49, 49), ramp_color(1.0));  // its own p99: full scale
  EXPECT_EQ(ramp_color(0), (Rgb{40, 70, 200}));
  EXPECT_EQ(ramp_color(1), (Rgb{240, 60, 40}));
  EXPECT_EQ(ramp_color(2), ramp_color(1));
  BevRenderOptions h = o;
  h.coloring = PointColoring::kHeight;
  h.height_min = -1;
  h.height_max = 1;
  EXPECT_EQ(render_bev(one_point_sample(0.5, 0.5), h).at(49, 49), ramp_color(0.5));  // z = 0
}

TEST(BevRender, BoxesAreRotatedOutlines) {
  auto s = one_point_sample(40, 40);
  toda::data::Box3D box;
  box.center = Eigen::Vector3d(10, 0, 0);
  box.size = Eigen::Vector3d(8, 4, 2);
  box.heading = M_PI / 2;  // long side along y
  s.frame.boxes.push_back(box);
  s.box_origin.push_back(Origin::kPasted);
  BevRenderOptions o = plain();
  o.draw_boxes = true;
  const RgbImage img = render_bev(s, o);
  const Rgb c = origin_color(Origin::kPasted);
  // Footprint x in [8, 12], y in [-4, 4]: rows 38..42, columns 46..54.
  EXPECT_EQ(img.at(54, 42), c);  // corner (8, -4)
  EXPECT_EQ(img.at(46, 38), c);  // corner (12, 4)
  EXPECT_EQ(img.at(50, 42), c);  // middle of the rear edge x = 8
  EXPECT_NE(img.at(52, 40), c);  // inside, off the heading tick
  EXPECT_EQ(img.at(48, 40), c);  // the heading tick runs from the centre towards +y (left)
}

TEST(BevRender, SectorsTintTheirWedge) {
  auto s = one_point_sample(100, 100);  // off the picture
  BevRenderOptions o = plain();
  o.sectors = {{-M_PI / 4, M_PI / 2}};  // ahead, +-45 degrees
  const RgbImage img = render_bev(s, o);
  EXPECT_NE(img.at(50, 20), background_color());  // 30 m ahead
  EXPECT_EQ(img.at(50, 80), background_color());  // 30 m behind
  EXPECT_EQ(img.at(20, 50), background_color());  // 30 m left
}

TEST(BevRender, RefusesBadOptions) {
  const auto s = one_point_sample(0, 0);
  BevRenderOptions o = plain();
  o.size = 4;
  EXPECT_THROW(render_bev(s, o), std::invalid_argument);
  o = plain();
  o.half_extent = 0;
  EXPECT_THROW(render_bev(s, o), std::invalid_argument);
  o = plain();
  o.coloring = PointColoring::kOrigin;
  auto no_origin = s;
  no_origin.point_origin.clear();
  EXPECT_THROW(render_bev(no_origin, o), std::invalid_argument);
  EXPECT_THROW(parse_point_coloring("rainbow"), std::invalid_argument);
  EXPECT_EQ(parse_point_coloring("origin"), PointColoring::kOrigin);
}

}  // namespace
}  // namespace toda::client
