// Line plots and training curves: tick values and labels, the bitmap font,
// a PNG that an independent decoder reads back at the requested size,
// curve pixels that move when the data does (and only in that panel), and
// the errors for bad sizes, series and logs.
#include "client/line_plot.h"

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "augment/data/dataset.h"
#include "client/curve_plot_command.h"
#include "client/png_image.h"

namespace toda::client {
namespace {

std::uint32_t be32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(s[at + static_cast<std::size_t>(i)]);
  return v;
}

int paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
}

// A decoder of 8-bit RGB non-interlaced PNGs, written from the PNG spec.
RgbImage decode_png(const std::string& png) {
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  int width = 0, height = 0;
  std::string idat;
  for (std::size_t at = 8; at + 12 <= png.size();) {
    const std::uint32_t len = be32(png, at);
    const std::string type = png.substr(at + 4, 4);
    const std::string data = png.substr(at + 8, len);
    if (type == "IHDR") {
      width = static_cast<int>(be32(data, 0));
      height = static_cast<int>(be32(data, 4));
      EXPECT_EQ(data[8], 8);  // bit depth
      EXPECT_EQ(data[9], 2);  // RGB
    } else if (type == "IDAT") {
      idat += data;
    }
    at += 12 + len;
  }
  const std::size_t stride = static_cast<std::size_t>(width) * 3;
  std::vector<unsigned char> raw((stride + 1) * static_cast<std::size_t>(height));
  uLongf raw_size = static_cast<uLongf>(raw.size());
  EXPECT_EQ(uncompress(raw.data(), &raw_size, reinterpret_cast<const Bytef*>(idat.data()),
                       static_cast<uLong>(idat.size())),
            Z_OK);
  RgbImage img(width, height);
  std::vector<int> prev(stride, 0), cur(stride, 0);
  for (int y = 0; y < height; ++y) {
    const unsigned char* line = raw.data() + static_cast<std::size_t>(y) * (stride + 1);
    const int filter = line[0];
    for (std::size_t i = 0; i < stride; ++i) {
      const int x = line[i + 1];
      const int a = i >= 3 ? cur[i - 3] : 0, b = prev[i], c = i >= 3 ? prev[i - 3] : 0;
      int v = x;
      if (filter == 1) v = x + a;
      if (filter == 2) v = x + b;
      if (filter == 3) v = x + (a + b) / 2;
      if (filter == 4) v = x + paeth(a, b, c);
      cur[i] = v & 0xFF;
    }
    for (int x = 0; x < width; ++x)
      img.set(x, y, Rgb{static_cast<std::uint8_t>(cur[static_cast<std::size_t>(x) * 3]),
                        static_cast<std::uint8_t>(cur[static_cast<std::size_t>(x) * 3 + 1]),
                        static_cast<std::uint8_t>(cur[static_cast<std::size_t>(x) * 3 + 2])});
    prev = cur;
  }
  return img;
}

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "/toda_line_plot_" + std::to_string(::getpid()) + "_" + name;
}

void write_log(const std::string& path, double loss_scale, double ap) {
  std::ofstream out(path);
  for (int s = 1; s <= 40; ++s) {
    const double total = loss_scale * 4.0 / s;
    out << "{\"type\":\"step\",\"stage\":\"train\",\"epoch\":" << (s - 1) / 10 << ",\"step\":" << s
        << ",\"loss\":{\"total\":" << total << ",\"heatmap\":" << 0.6 * total << ",\"loc\":" << 0.4 * total
        << "},\"lr\":0.001,\"wall_s\":" << s << "}\n";
    if (s % 10 == 0)
      out << "{\"type\":\"eval\",\"stage\":\"train\",\"epoch\":" << s / 10 << ",\"step\":" << s
          << ",\"metrics\":{\"classes\":{\"car\":{\"mean_distance_ap\":" << ap * s / 40
          << ",\"kitti_apbev_r40\":null}}}}\n";
  }
}

TEST(NiceTicks, CoverTheRangeInRoundSteps) {
  EXPECT_EQ(nice_ticks(0, 1, 6), (std::vector<double>{0, 0.2, 0.4, 0.6000000000000001, 0.8, 1}));
  const std::vector<double> t = nice_ticks(3, 97, 5);  // raw step 23.5 -> 50
  EXPECT_EQ(t, (std::vector<double>{0, 50, 100}));
  for (const auto& [lo, hi] : std::vector<std::pair<double, double>>{{-3.7, 12.2}, {0.013, 0.029}, {1, 1e4}}) {
    const std::vector<double> ticks = nice_ticks(lo, hi, 6);
    ASSERT_GE(ticks.size(), 2u);
    EXPECT_LE(ticks.front(), lo);
    EXPECT_GE(ticks.back(), hi);
    const double step = ticks[1] - ticks[0];
    const double mantissa = step / std::pow(10.0, std::floor(std::log10(step)));
    EXPECT_TRUE(std::abs(mantissa - 1) < 1e-9 || std::abs(mantissa - 2) < 1e-9 || std::abs(mantissa - 5) < 1e-9)
        << step;
  }
  EXPECT_THROW(nice_ticks(1, 1, 5), std::invalid_argument);
  EXPECT_THROW(nice_ticks(0, NAN, 5), std::invalid_argument);
}

TEST(TickLabel, UsesTheDecimalsOfTheStep) {
  EXPECT_EQ(tick_label(0.2, 0.2), "0.2");
  EXPECT_EQ(tick_label(100, 50), "100");
  EXPECT_EQ(tick_label(0.25, 0.05), "0.25");
  EXPECT_EQ(tick_label(0, 0.5), "0.0");
  EXPECT_EQ(tick_label(1e-5, 1e-5), "1e-05");
}

TEST(BitmapFont, DrawsInsideTheTextBoxAndTellsGlyphsApart) {
  RgbImage a(60, 20, Rgb{255, 255, 255}), b(60, 20, Rgb{255, 255, 255});
  draw_text(a, 2, 3, "17", Rgb{0, 0, 0});
  draw_text(b, 2, 3, "71", Rgb{0, 0, 0});
  EXPECT_EQ(text_width("17"), 11);
  int inked = 0;
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 60; ++x)
      if (a.at(x, y) != Rgb{255, 255, 255}) {
        ++inked;
        EXPECT_TRUE(x >= 2 && x < 2 + 11 && y >= 3 && y < 10) << x << "," << y;
      }
  EXPECT_GT(inked, 10);
  EXPECT_NE(a.pixels, b.pixels);
  RgbImage upper(60, 20), lower(60, 20);
  draw_text(upper, 0, 0, "AP", Rgb{255, 0, 0});
  draw_text(lower, 0, 0, "ap", Rgb{255, 0, 0});
  EXPECT_EQ(upper.pixels, lower.pixels);  // lower case is drawn as upper case
}

TEST(CurvePlot, ThePngDecodesAtItsSizeAndTheCurvesFollowTheData) {
  const std::string log_a = temp_path("a.jsonl"), log_b = temp_path("b.jsonl");
  write_log(log_a, 1.0, 0.8);
  write_log(log_b, 2.0, 0.8);  // same AP, larger loss
  const TrainingCurves a = read_training_curves(log_a);
  ASSERT_EQ(a.steps.size(), 40u);
  ASSERT_EQ(a.eval_epochs.size(), 4u);
  EXPECT_EQ(a.loss.size(), 3u);
  EXPECT_NEAR(a.eval_metrics.at("car AP").back(), 0.8, 1e-12);
  EXPECT_TRUE(std::isnan(a.eval_metrics.at("car AP_BEV R40").back()));

  const std::string png_a = temp_path("a.png"), png_b = temp_path("b.png");
  write_png(png_a, render_panels(curve_panels(a, "test"), 400, 300));
  write_png(png_b, render_panels(curve_panels(read_training_curves(log_b), "test"), 400, 300));
  const auto read = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  const RgbImage img_a = decode_png(read(png_a));
  const RgbImage img_b = decode_png(read(png_b));
  EXPECT_EQ(img_a.width, 800);
  EXPECT_EQ(img_a.height, 300);
  // The loss curve's colour is there, and its pixels moved: in the loss
  // panel only, since the AP panel's data did not change.
  int total_pixels = 0, changed_left = 0, changed_right = 0;
  for (int y = 0; y < 300; ++y)
    for (int x = 0; x < 800; ++x) {
      if (img_a.at(x, y) == Rgb{31, 119, 180} && x < 400) ++total_pixels;
      if (img_a.at(x, y) != img_b.at(x, y)) ++(x < 400 ? changed_left : changed_right);
    }
  EXPECT_GT(total_pixels, 100);
  EXPECT_GT(changed_left, 100);
  EXPECT_EQ(changed_right, 0);
  std::remove(log_a.c_str());
  std::remove(log_b.c_str());
  std::remove(png_a.c_str());
  std::remove(png_b.c_str());
}

TEST(CurvePlot, AHigherPointIsDrawnHigher) {
  const auto row_of = [](double y_value) {
    PlotPanel p;
    p.y_range = std::make_pair(0.0, 1.0);
    p.series.push_back({"", {0, 1}, {y_value, y_value}, Rgb{255, 0, 0}});
    const RgbImage img = render_line_plot(p, 300, 200);
    for (int y = 0; y < 200; ++y)
      if (img.at(150, y) == Rgb{255, 0, 0}) return y;
    return -1;
  };
  const int low = row_of(0.2), high = row_of(0.8);
  ASSERT_GE(low, 0);
  ASSERT_GE(high, 0);
  EXPECT_LT(high, low);  // image rows grow downwards
}

TEST(CurvePlot, RejectsBadInput) {
  PlotPanel p;
  EXPECT_THROW(render_line_plot(p, 100, 200), std::invalid_argument);
  EXPECT_THROW(render_line_plot(p, 300, 50), std::invalid_argument);
  p.series.push_back({"bad", {0, 1, 2}, {1, 2}, Rgb{}});
  EXPECT_THROW(render_line_plot(p, 300, 200), std::invalid_argument);
  PlotPanel log;
  log.log_y = true;
  log.y_range = std::make_pair(-1.0, 1.0);
  EXPECT_THROW(render_line_plot(log, 300, 200), std::invalid_argument);
  EXPECT_THROW(render_panels({}, 300, 200), std::invalid_argument);

  const std::string path = temp_path("bad.jsonl");
  {
    std::ofstream out(path);
    out << "{\"type\":\"step\",\"step\":1,\"loss\":{\"total\":1}}\nnot json\n";
  }
  try {
    read_training_curves(path);
    ADD_FAILURE() << "no error";
  } catch (const data::DatasetError& e) {
    EXPECT_NE(std::string(e.what()).find(":2:"), std::string::npos) << e.what();
  }
  {
    std::ofstream out(path);
    out << "{\"type\":\"eval\",\"epoch\":1,\"metrics\":{}}\n";
  }
  EXPECT_THROW(read_training_curves(path), data::DatasetError);  // no step lines
  EXPECT_THROW(read_training_curves(temp_path("missing.jsonl")), data::DatasetError);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace toda::client
