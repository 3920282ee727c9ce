#include "client/png_image.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "augment/data/dataset.h"

namespace toda::client {
namespace {

std::uint32_t be32(const std::string& s, std::size_t at) {
  return (static_cast<std::uint32_t>(static_cast<unsigned char>(s[at])) << 24) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 1])) << 16) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 2])) << 8) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + 3]));
}

struct Chunk {
  std::string type, data;
};

// Splits a PNG into its chunks, checking the signature and every CRC.
std::vector<Chunk> chunks_of(const std::string& png) {
  std::vector<Chunk> out;
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  std::size_t at = 8;
  while (at + 12 <= png.size()) {
    const std::uint32_t length = be32(png, at);
    Chunk c{png.substr(at + 4, 4), png.substr(at + 8, length)};
    const std::string typed = png.substr(at + 4, 4 + length);
    const uLong crc = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(typed.data()), static_cast<uInt>(typed.size()));
    EXPECT_EQ(be32(png, at + 8 + length), static_cast<std::uint32_t>(crc)) << "CRC of " << c.type;
    out.push_back(c);
    at += 12 + length;
  }
  EXPECT_EQ(at, png.size());
  return out;
}

int paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
}

// An independent decoder for 8-bit RGB, non-interlaced (PNG spec, section 9).
RgbImage decode(const std::string& png) {
  const auto chunks = chunks_of(png);
  EXPECT_GE(chunks.size(), 3u);
  EXPECT_EQ(chunks.front().type, "IHDR");
  EXPECT_EQ(chunks.back().type, "IEND");
  EXPECT_TRUE(chunks.back().data.empty());
  const std::string& ihdr = chunks.front().data;
  EXPECT_EQ(ihdr.size(), 13u);
  const int w = static_cast<int>(be32(ihdr, 0)), h = static_cast<int>(be32(ihdr, 4));
  EXPECT_EQ(ihdr.substr(8), std::string("\x08\x02\x00\x00\x00", 5));  // depth 8, RGB, deflate, filter 0, no interlace
  std::string idat;
  for (const auto& c : chunks)
    if (c.type == "IDAT") idat += c.data;
  const std::size_t stride = static_cast<std::size_t>(w) * 3;
  std::vector<unsigned char> raw((stride + 1) * static_cast<std::size_t>(h));
  uLongf raw_size = static_cast<uLongf>(raw.size());
  EXPECT_EQ(uncompress(raw.data(), &raw_size, reinterpret_cast<const Bytef*>(idat.data()), static_cast<uLong>(idat.size())), Z_OK);
  EXPECT_EQ(raw_size, raw.size());
  RgbImage img(w, h);
  for (int y = 0; y < h; ++y) {
    const unsigned char* line = raw.data() + static_cast<std::size_t>(y) * (stride + 1);
    const int type = line[0];
    EXPECT_LE(type, 4);
    for (std::size_t i = 0; i < stride; ++i) {
      const std::size_t at = static_cast<std::size_t>(y) * stride + i;
      const int a = i >= 3 ? img.pixels[at - 3] : 0;
      const int b = y > 0 ? img.pixels[at - stride] : 0;
      const int c = (y > 0 && i >= 3) ? img.pixels[at - stride - 3] : 0;
      const int pred = type == 0 ? 0 : type == 1 ? a : type == 2 ? b : type == 3 ? (a + b) / 2 : paeth(a, b, c);
      img.pixels[at] = static_cast<std::uint8_t>(line[1 + i] + pred);
    }
  }
  return img;
}

TEST(PngImage, DecodesBackToTheSamePixels) {
  // Noise, gradients and flat areas exercise every filter.
  RgbImage img(37, 23, {10, 20, 30});
  std::uint32_t state = 12345;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      state = state * 1664525u + 1013904223u;
      if (y < 8) img.set(x, y, {static_cast<std::uint8_t>(state >> 24), static_cast<std::uint8_t>(state >> 16), static_cast<std::uint8_t>(state >> 8)});
      else if (y < 16) img.set(x, y, {static_cast<std::uint8_t>(x * 7), static_cast<std::uint8_t>(y * 11), static_cast<std::uint8_t>(x + y)});
    }
  const std::string png = encode_png(img);
  const RgbImage back = decode(png);
  EXPECT_EQ(back.width, 37);
  EXPECT_EQ(back.height, 23);
  EXPECT_EQ(back.pixels, img.pixels);
  // Other zlib levels decode to the same pixels.
  EXPECT_EQ(decode(encode_png(img, 0)).pixels, img.pixels);
  EXPECT_EQ(decode(encode_png(img, 1)).pixels, img.pixels);
}

TEST(PngImage, IsReadBySystemTools) {
  // Python's zlib and struct as a second, independent reader (skipped without python3).
  if (std::system("python3 -c 'import zlib' >/dev/null 2>&1") != 0) GTEST_SKIP() << "python3 not available";
  RgbImage img(5, 3, {1, 2, 3});
  img.set(4, 2, {250, 128, 7});
  const std::string path = ::testing::TempDir() + "/toda_png_" + std::to_string(::getpid()) + ".png";
  write_png(path, img);
  const std::string script =
      "import struct,zlib,sys\n"
      "d=open(sys.argv[1],'rb').read(); assert d[:8]==b'\\x89PNG\\r\\n\\x1a\\n'\n"
      "p=8; idat=b''\n"
      "while p<len(d):\n"
      " n,=struct.unpack('>I',d[p:p+4]); t=d[p+4:p+8]; c=d[p+8:p+8+n]\n"
      " assert struct.unpack('>I',d[p+8+n:p+12+n])[0]==zlib.crc32(t+c)\n"
      " idat+=c if t==b'IDAT' else b''; p+=12+n\n"
      "raw=zlib.decompress(idat); assert len(raw)==3*(1+5*3)\n"
      "print('ok')\n";
  const std::string py = path + ".py";
  std::ofstream(py) << script;
  EXPECT_EQ(std::system(("python3 " + py + " " + path + " >/dev/null").c_str()), 0);
  std::remove(py.c_str());
  std::remove(path.c_str());
}

TEST(PngImage, RefusesBadImagesAndPaths) {
  RgbImage img(4, 4);
  img.pixels.pop_back();
  EXPECT_THROW(encode_png(img), std::invalid_argument);
  EXPECT_THROW(RgbImage(0, 5), std::invalid_argument);
  EXPECT_THROW(encode_png(RgbImage(2, 2), 10), std::invalid_argument);
  EXPECT_THROW(write_png("/nonexistent/dir/x.png", RgbImage(2, 2)), toda::data::DatasetError);
  RgbImage ok(3, 3);
  ok.set(-1, 0, {255, 0, 0});  // clipped, no throw
  ok.set(3, 3, {255, 0, 0});
  EXPECT_EQ(ok.at(0, 0), (Rgb{0, 0, 0}));
  EXPECT_THROW(ok.at(3, 0), std::out_of_range);
  ok.blend(1, 1, {200, 100, 50}, 0.5);
  EXPECT_EQ(ok.at(1, 1), (Rgb{100, 50, 25}));
}

}  // namespace
}  // namespace toda::client
