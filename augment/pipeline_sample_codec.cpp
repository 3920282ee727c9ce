#include "augment/pipeline_sample_codec.h"

#include <zlib.h>

#include <cstring>
#include <fstream>
#include <sstream>

#include "augment/data/dataset.h"

namespace toda::augment {

namespace {

using toda::data::DatasetError;

constexpr char kMagic[8] = {'T', 'O', 'D', 'A', 'S', 'M', 'P', 'L'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint64_t kMaxPoints = std::uint64_t{1} << 32;
constexpr bool kLittleEndianHost = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

class Writer {
 public:
  void bytes(const void* p, std::size_t n) { out_.append(static_cast<const char*>(p), n); }
  template <typename T>
  void le(T value) {  // integers and floats, little-endian whatever the host
    unsigned char b[sizeof(T)];
    std::uint64_t bits = 0;
    std::memcpy(&bits, &value, sizeof(T));
    for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = static_cast<unsigned char>(bits >> (8 * i));
    bytes(b, sizeof(T));
  }
  // n values, each little-endian (one copy on a little-endian host).
  template <typename T>
  void array(const T* p, std::size_t n) {
    if constexpr (kLittleEndianHost) {
      bytes(p, n * sizeof(T));
    } else {
      for (std::size_t i = 0; i < n; ++i) le<T>(p[i]);
    }
  }
  void str(const std::string& s) {
    le<std::uint32_t>(static_cast<std::uint32_t>(s.size()));
    bytes(s.data(), s.size());
  }
  std::string& out() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(const std::string& bytes, std::size_t end, std::string where) : in_(bytes), end_(end), where_(std::move(where)) {}
  [[noreturn]] void fail(const std::string& what) const {
    throw DatasetError(where_ + ": offset " + std::to_string(pos_) + ": " + what);
  }
  void need(std::size_t n) const {
    if (n > end_ - pos_) fail("truncated (needs " + std::to_string(n) + " more bytes)");
  }
  template <typename T>
  T le() {
    need(sizeof(T));
    std::uint64_t bits = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i)
      bits |= static_cast<std::uint64_t>(static_cast<unsigned char>(in_[pos_ + i])) << (8 * i);
    pos_ += sizeof(T);
    T value;
    std::memcpy(&value, &bits, sizeof(T));
    return value;
  }
  template <typename T>
  void array(T* p, std::size_t n) {
    if constexpr (kLittleEndianHost) {
      need(n * sizeof(T));
      std::memcpy(p, in_.data() + pos_, n * sizeof(T));
      pos_ += n * sizeof(T);
    } else {
      for (std::size_t i = 0; i < n; ++i) p[i] = le<T>();
    }
  }
  std::string str() {
    const auto n = le<std::uint32_t>();
    need(n);
    std::string s = in_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  void expect(const char* p, std::size_t n, const std::string& what) {
    need(n);
    if (std::memcmp(in_.data() + pos_, p, n) != 0) fail("not " + what);
    pos_ += n;
  }
  std::size_t pos() const { return pos_; }

 private:
  const std::string& in_;
  std::size_t end_;
  std::string where_;
  std::size_t pos_ = 0;
};

std::uint32_t crc_of(const std::string& bytes, std::size_t n) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const auto* p = reinterpret_cast<const Bytef*>(bytes.data());
  std::size_t done = 0;
  while (done < n) {  // crc32 takes a uInt length
    const std::size_t chunk = std::min<std::size_t>(n - done, 1u << 30);
    crc = crc32(crc, p + done, static_cast<uInt>(chunk));
    done += chunk;
  }
  return static_cast<std::uint32_t>(crc);
}

}  // namespace

std::string encode_sample(const Sample& sample) {
  const auto& f = sample.frame;
  const std::int64_t n = f.points.size();
  check_sample(sample, "encode_sample", /*allow_empty=*/true);
  Writer w;
  w.bytes(kMagic, sizeof kMagic);
  w.le<std::uint32_t>(kVersion);
  w.le<std::uint8_t>(static_cast<std::uint8_t>(f.dataset));
  w.le<std::uint8_t>(sample.labels == FrameLabels::kPseudo ? 1 : 0);
  w.le<std::uint8_t>(static_cast<std::uint8_t>((f.points.has_ring() ? 1 : 0) | (f.points.has_time() ? 2 : 0)));
  w.le<std::uint8_t>(0);
  w.str(f.frame_id);
  w.str(f.sequence_id);
  w.str(f.sensor);
  w.le<std::int64_t>(f.timestamp_us);
  for (int k = 0; k < 16; ++k) w.le<double>(f.pose.matrix().data()[k]);
  w.le<std::uint64_t>(static_cast<std::uint64_t>(n));
  w.out().reserve(w.out().size() + static_cast<std::size_t>(n) * 24 + f.boxes.size() * 96 + 64);
  const auto count = static_cast<std::size_t>(n);
  w.array(f.points.xyzi.data(), 4 * count);
  if (f.points.has_ring()) w.array(f.points.ring.data(), count);
  if (f.points.has_time()) w.array(f.points.time.data(), count);
  static_assert(sizeof(Origin) == 1, "origins are stored as one byte");
  w.array(reinterpret_cast<const std::uint8_t*>(sample.point_origin.data()), count);
  w.le<std::uint32_t>(static_cast<std::uint32_t>(f.boxes.size()));
  for (std::size_t b = 0; b < f.boxes.size(); ++b) {
    const auto& box = f.boxes[b];
    for (int k = 0; k < 3; ++k) w.le<double>(box.center[k]);
    for (int k = 0; k < 3; ++k) w.le<double>(box.size[k]);
    w.le<double>(box.heading);
    w.le<std::uint8_t>(static_cast<std::uint8_t>(box.cls));
    w.le<float>(box.score);
    w.le<std::int32_t>(box.num_points);
    w.le<std::uint8_t>(static_cast<std::uint8_t>(sample.box_origin[b]));
    w.le<std::uint8_t>(box.velocity ? 1 : 0);
    if (box.velocity) {
      w.le<double>(box.velocity->x());
      w.le<double>(box.velocity->y());
    }
    w.str(box.label);
    w.str(box.id);
  }
  w.le<std::uint32_t>(crc_of(w.out(), w.out().size()));
  return std::move(w.out());
}

Sample decode_sample(const std::string& bytes, const std::string& where) {
  if (bytes.size() < sizeof kMagic + 8)
    throw DatasetError(where + ": " + std::to_string(bytes.size()) + " bytes is too short for a sample");
  const std::size_t body = bytes.size() - 4;
  // The CRC sits in the last 4 bytes; check it before trusting any length.
  std::uint32_t stored = 0;
  for (std::size_t i = 0; i < 4; ++i)
    stored |= static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[body + i])) << (8 * i);
  if (stored != crc_of(bytes, body)) throw DatasetError(where + ": CRC mismatch (corrupted or not a sample)");
  Reader r(bytes, body, where);
  r.expect(kMagic, sizeof kMagic, "a toda sample (bad magic)");
  if (const auto v = r.le<std::uint32_t>(); v != kVersion) r.fail("unsupported version " + std::to_string(v));
  Sample s;
  auto& f = s.frame;
  const auto dataset = r.le<std::uint8_t>();
  if (dataset > 2) r.fail("bad dataset code " + std::to_string(dataset));
  f.dataset = static_cast<toda::data::DatasetKind>(dataset);
  const auto labels = r.le<std::uint8_t>();
  if (labels > 1) r.fail("bad labels code " + std::to_string(labels));
  s.labels = labels ? FrameLabels::kPseudo : FrameLabels::kGroundTruth;
  const auto channels = r.le<std::uint8_t>();
  if (channels > 3) r.fail("bad channel flags " + std::to_string(channels));
  if (r.le<std::uint8_t>() != 0) r.fail("reserved byte is not 0");
  f.frame_id = r.str();
  f.sequence_id = r.str();
  f.sensor = r.str();
  f.timestamp_us = r.le<std::int64_t>();
  for (int k = 0; k < 16; ++k) f.pose.matrix().data()[k] = r.le<double>();
  const auto n = r.le<std::uint64_t>();
  if (n > kMaxPoints) r.fail("point count " + std::to_string(n) + " is implausible");
  const std::size_t per_point = 16 + ((channels & 1) ? 2 : 0) + ((channels & 2) ? 4 : 0) + 1;
  r.need(static_cast<std::size_t>(n) * per_point);
  f.points.xyzi.resize(static_cast<Eigen::Index>(n), 4);
  const auto count = static_cast<std::size_t>(n);
  r.array(f.points.xyzi.data(), 4 * count);
  if (channels & 1) {
    f.points.ring.resize(count);
    r.array(f.points.ring.data(), count);
  }
  if (channels & 2) {
    f.points.time.resize(count);
    r.array(f.points.time.data(), count);
  }
  std::vector<std::uint8_t> origins(count);
  const std::size_t origins_at = r.pos();
  r.array(origins.data(), count);
  s.point_origin.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    if (origins[i] > 3)
      throw DatasetError(where + ": offset " + std::to_string(origins_at + i) + ": bad point origin " +
                         std::to_string(origins[i]));
    s.point_origin[i] = static_cast<Origin>(origins[i]);
  }
  const auto boxes = r.le<std::uint32_t>();
  r.need(static_cast<std::size_t>(boxes) * 75);  // the fixed part of a box
  for (std::uint32_t b = 0; b < boxes; ++b) {
    toda::data::Box3D box;
    for (int k = 0; k < 3; ++k) box.center[k] = r.le<double>();
    for (int k = 0; k < 3; ++k) box.size[k] = r.le<double>();
    box.heading = r.le<double>();
    const auto cls = r.le<std::uint8_t>();
    if (cls > static_cast<std::uint8_t>(toda::data::ObjectClass::kOther)) r.fail("bad class " + std::to_string(cls));
    box.cls = static_cast<toda::data::ObjectClass>(cls);
    box.score = r.le<float>();
    box.num_points = r.le<std::int32_t>();
    const auto origin = r.le<std::uint8_t>();
    if (origin > 3) r.fail("bad box origin " + std::to_string(origin));
    const auto has_velocity = r.le<std::uint8_t>();
    if (has_velocity > 1) r.fail("bad velocity flag");
    if (has_velocity) {
      const double vx = r.le<double>();
      const double vy = r.le<double>();
      box.velocity = Eigen::Vector2d(vx, vy);
    }
    box.label = r.str();
    box.id = r.str();
    f.boxes.push_back(std::move(box));
    s.box_origin.push_back(static_cast<Origin>(origin));
  }
  if (r.pos() != body) r.fail(std::to_string(body - r.pos()) + " trailing bytes");
  return s;
}

void write_sample_file(const std::string& path, const Sample& sample) {
  const std::string bytes = encode_sample(sample);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw DatasetError(path + ": cannot open for writing");
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw DatasetError(path + ": write failed");
}

Sample read_sample_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError(path + ": cannot open the sample file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw DatasetError(path + ": read failed");
  return decode_sample(text.str(), path);
}

std::uint64_t fingerprint(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace toda::augment
