#include "client/png_image.h"

#include <zlib.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <stdexcept>

#include "augment/data/dataset.h"

namespace toda::client {

namespace {

constexpr int kMaxSide = 1 << 15;

void put_be32(std::string& out, std::uint32_t v) {
  out.push_back(static_cast<char>(v >> 24));
  out.push_back(static_cast<char>(v >> 16));
  out.push_back(static_cast<char>(v >> 8));
  out.push_back(static_cast<char>(v));
}

void put_chunk(std::string& out, const char type[4], const std::string& data) {
  put_be32(out, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = out.size();
  out.append(type, 4);
  out += data;
  const auto* p = reinterpret_cast<const Bytef*>(out.data() + start);
  const uLong crc = crc32(crc32(0L, Z_NULL, 0), p, static_cast<uInt>(out.size() - start));
  put_be32(out, static_cast<std::uint32_t>(crc));
}

std::uint8_t paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return static_cast<std::uint8_t>(a);
  return static_cast<std::uint8_t>(pb <= pc ? b : c);
}

// Row y filtered with `type` into out[0..stride) (without the type byte).
void filter_row(const std::uint8_t* row, const std::uint8_t* prev, std::size_t stride, int type, std::uint8_t* out) {
  constexpr std::size_t bpp = 3;
  for (std::size_t i = 0; i < stride; ++i) {
    const int a = i >= bpp ? row[i - bpp] : 0;
    const int b = prev ? prev[i] : 0;
    const int c = (prev && i >= bpp) ? prev[i - bpp] : 0;
    int predicted = 0;
    switch (type) {
      case 0: predicted = 0; break;
      case 1: predicted = a; break;
      case 2: predicted = b; break;
      case 3: predicted = (a + b) / 2; break;
      case 4: predicted = paeth(a, b, c); break;
    }
    out[i] = static_cast<std::uint8_t>(row[i] - predicted);
  }
}

}  // namespace

RgbImage::RgbImage(int w, int h, Rgb fill) : width(w), height(h) {
  if (w <= 0 || h <= 0 || w > kMaxSide || h > kMaxSide)
    throw std::invalid_argument("RgbImage: size " + std::to_string(w) + "x" + std::to_string(h) + " is not in 1.." +
                                std::to_string(kMaxSide));
  pixels.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  for (std::size_t i = 0; i < pixels.size(); i += 3) {
    pixels[i] = fill.r;
    pixels[i + 1] = fill.g;
    pixels[i + 2] = fill.b;
  }
}

Rgb RgbImage::at(int x, int y) const {
  if (!contains(x, y)) throw std::out_of_range("RgbImage::at(" + std::to_string(x) + ", " + std::to_string(y) + ")");
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 3;
  return {pixels[i], pixels[i + 1], pixels[i + 2]};
}

void RgbImage::set(int x, int y, Rgb c) {
  if (!contains(x, y)) return;
  const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 3;
  pixels[i] = c.r;
  pixels[i + 1] = c.g;
  pixels[i + 2] = c.b;
}

void RgbImage::blend(int x, int y, Rgb c, double alpha) {
  if (!contains(x, y)) return;
  const Rgb old = at(x, y);
  auto mix = [alpha](std::uint8_t a, std::uint8_t b) {
    return static_cast<std::uint8_t>(std::clamp(a + alpha * (b - a) + 0.5, 0.0, 255.0));
  };
  set(x, y, {mix(old.r, c.r), mix(old.g, c.g), mix(old.b, c.b)});
}

std::string encode_png(const RgbImage& image, int level) {
  if (image.width <= 0 || image.height <= 0 || image.width > kMaxSide || image.height > kMaxSide)
    throw std::invalid_argument("encode_png: size " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                                " is not in 1.." + std::to_string(kMaxSide));
  const std::size_t stride = static_cast<std::size_t>(image.width) * 3;
  if (image.pixels.size() != stride * static_cast<std::size_t>(image.height))
    throw std::invalid_argument("encode_png: " + std::to_string(image.pixels.size()) + " pixel bytes for a " +
                                std::to_string(image.width) + "x" + std::to_string(image.height) + " RGB image");
  if (level < 0 || level > 9) throw std::invalid_argument("encode_png: zlib level " + std::to_string(level));

  std::vector<std::uint8_t> filtered((stride + 1) * static_cast<std::size_t>(image.height));
  std::vector<std::uint8_t> candidate(stride);
  for (int y = 0; y < image.height; ++y) {
    const std::uint8_t* row = image.pixels.data() + static_cast<std::size_t>(y) * stride;
    const std::uint8_t* prev = y > 0 ? row - stride : nullptr;
    std::uint8_t* out = filtered.data() + static_cast<std::size_t>(y) * (stride + 1);
    long best = -1;
    for (int type = 0; type < 5; ++type) {
      filter_row(row, prev, stride, type, candidate.data());
      long cost = 0;  // sum of |signed byte|
      for (std::uint8_t v : candidate) cost += v < 128 ? v : 256 - v;
      if (best < 0 || cost < best) {
        best = cost;
        out[0] = static_cast<std::uint8_t>(type);
        std::copy(candidate.begin(), candidate.end(), out + 1);
      }
    }
  }
  uLongf packed_size = compressBound(static_cast<uLong>(filtered.size()));
  std::string packed(packed_size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size, filtered.data(),
                static_cast<uLong>(filtered.size()), level) != Z_OK)
    throw std::runtime_error("encode_png: zlib compress2 failed");
  packed.resize(packed_size);

  std::string png("\x89PNG\r\n\x1a\n", 8);
  std::string ihdr;
  put_be32(ihdr, static_cast<std::uint32_t>(image.width));
  put_be32(ihdr, static_cast<std::uint32_t>(image.height));
  ihdr.push_back(8);  // bit depth
  ihdr.push_back(2);  // colour type: RGB
  ihdr.push_back(0);  // compression: deflate
  ihdr.push_back(0);  // filter method 0
  ihdr.push_back(0);  // no interlace
  put_chunk(png, "IHDR", ihdr);
  put_chunk(png, "IDAT", packed);
  put_chunk(png, "IEND", "");
  return png;
}

void write_png(const std::string& path, const RgbImage& image) {
  const std::string bytes = encode_png(image);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw toda::data::DatasetError(path + ": cannot open for writing");
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw toda::data::DatasetError(path + ": write failed");
}

}  // namespace toda::client
