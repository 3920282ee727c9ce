// RgbImage and a small PNG encoder for it (the BEV pictures of `toda viz`).
//
// encode_png writes an 8-bit RGB, non-interlaced PNG: the signature, IHDR,
// one IDAT holding the zlib stream (compress2) of the filtered scanlines,
// and IEND, each chunk with its big-endian length and the CRC-32 of its type
// and data. Each scanline takes the PNG filter (None, Sub, Up, Average,
// Paeth) whose output has the smallest sum of absolute values, the usual
// heuristic, so pictures stay small.
//
// Guarantees: any conforming decoder reads back exactly the pixels. An
// image with a zero or too large side, or whose buffer does not hold
// width * height * 3 bytes, throws std::invalid_argument; a file that cannot
// be written throws toda::data::DatasetError naming the path.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace toda::client {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb& o) const { return r == o.r && g == o.g && b == o.b; }
  bool operator!=(const Rgb& o) const { return !(*this == o); }
};

// Row-major RGB8, top row first.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  // width * height * 3

  RgbImage() = default;
  RgbImage(int w, int h, Rgb fill = {});
  bool contains(int x, int y) const { return x >= 0 && y >= 0 && x < width && y < height; }
  Rgb at(int x, int y) const;
  // Out-of-image writes are ignored (drawing clips).
  void set(int x, int y, Rgb c);
  // c blended over the pixel with weight alpha in [0, 1].
  void blend(int x, int y, Rgb c, double alpha);
};

// The PNG file's bytes. `level` is zlib's compression level (0..9).
std::string encode_png(const RgbImage& image, int level = 9);
void write_png(const std::string& path, const RgbImage& image);

}  // namespace toda::client
