#include "augment/pseudo_label_artifact.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"
#include "augment/data/waymo_crc32c.h"

namespace toda::augment {
namespace {

using toda::data::Box3D;
using toda::data::DatasetError;

constexpr char kMagic[8] = {'T', 'O', 'D', 'A', 'P', 'L', '0', '1'};
constexpr char kIndexMagic[8] = {'T', 'O', 'D', 'A', 'P', 'L', 'I', 'X'};
constexpr int kFormatVersion = 1;
constexpr std::uint32_t kMaxRecordBytes = 1u << 30;

template <typename T>
void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

void put_string(std::string& out, const std::string& s) {
  put<std::uint32_t>(out, static_cast<std::uint32_t>(s.size()));
  out.append(s);
}

// Bounds-checked reads from one record's bytes.
class Cursor {
 public:
  Cursor(const std::string& bytes, std::string where) : bytes_(bytes), where_(std::move(where)) {}
  template <typename T>
  T get(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string get_string(const char* what) {
    const auto n = get<std::uint32_t>(what);
    need(n, what);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  void get_bytes(void* dst, std::size_t n, const char* what) {
    need(n, what);
    std::memcpy(dst, bytes_.data() + pos_, n);
    pos_ += n;
  }
  bool at_end() const { return pos_ == bytes_.size(); }

 private:
  void need(std::size_t n, const char* what) const {
    if (bytes_.size() - pos_ < n) throw DatasetError(where_ + ": truncated while reading " + what);
  }
  const std::string& bytes_;
  std::string where_;
  std::size_t pos_ = 0;
};

std::string read_exact(std::ifstream& in, std::uint64_t offset, std::size_t n, const std::string& where,
                       const char* what) {
  std::string bytes(n, '\0');
  in.seekg(static_cast<std::streamoff>(offset));
  if (!in.read(bytes.data(), static_cast<std::streamsize>(n))) {
    throw DatasetError(where + ": truncated while reading " + what);
  }
  return bytes;
}

}  // namespace

std::uint64_t points_fingerprint(const toda::data::PointCloud& points) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (std::int64_t i = 0; i < points.size(); ++i) {
    for (int c = 0; c < 3; ++c) {
      const float v = points.xyzi(i, c);
      std::uint32_t bits;
      std::memcpy(&bits, &v, sizeof bits);
      for (int b = 0; b < 4; ++b) h = (h ^ ((bits >> (8 * b)) & 0xffu)) * 0x100000001b3ULL;
    }
  }
  return h;
}

PseudoLabelArtifactWriter::PseudoLabelArtifactWriter(std::string path, const std::string& header_json)
    : path_(std::move(path)), partial_(toda::data::temporary_path_for(path_, "partial")) {
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(header_json.empty() ? "{}" : header_json);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument("pseudo-label artifact header is not JSON: " + std::string(e.what()));
  }
  if (!header.is_object()) throw std::invalid_argument("pseudo-label artifact header must be a JSON object");
  header["format"] = "toda.pseudo_labels";
  header["format_version"] = kFormatVersion;
  const std::filesystem::path target(path_);
  if (target.has_parent_path()) std::filesystem::create_directories(target.parent_path());
  out_.open(partial_, std::ios::binary | std::ios::trunc);
  if (!out_) throw DatasetError(partial_ + ": cannot create the pseudo-label artifact");
  std::string head(kMagic, sizeof kMagic);
  put_string(head, header.dump());
  out_.write(head.data(), static_cast<std::streamsize>(head.size()));
}

PseudoLabelArtifactWriter::~PseudoLabelArtifactWriter() {
  if (!finished_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(partial_, ec);
  }
}

void PseudoLabelArtifactWriter::add(const std::string& frame_id, const toda::data::PointCloud& points,
                                    const std::vector<Box3D>& boxes, const PointGradient& gradient) {
  if (finished_) throw std::logic_error("pseudo-label artifact: add() after finish()");
  if (frame_id.empty()) throw std::invalid_argument("pseudo-label artifact: empty frame id");
  if (offsets_.count(frame_id)) throw std::invalid_argument("pseudo-label artifact: frame '" + frame_id + "' added twice");
  if (gradient.rows() != points.size()) {
    throw std::invalid_argument("pseudo-label artifact: frame '" + frame_id + "' has " + std::to_string(points.size()) +
                                " points but " + std::to_string(gradient.rows()) + " gradient rows");
  }
  if (!gradient.allFinite()) throw std::invalid_argument("pseudo-label artifact: frame '" + frame_id + "' has a non-finite gradient");
  std::string body;
  body.reserve(64 + boxes.size() * 64 + static_cast<std::size_t>(gradient.size()) * 4);
  put_string(body, frame_id);
  put<std::uint64_t>(body, points_fingerprint(points));
  put<std::int64_t>(body, points.size());
  put<std::uint32_t>(body, static_cast<std::uint32_t>(boxes.size()));
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const Box3D& b = boxes[i];
    const double v[7] = {b.center.x(), b.center.y(), b.center.z(), b.size.x(), b.size.y(), b.size.z(), b.heading};
    for (double x : v) {
      if (!std::isfinite(x)) {
        throw std::invalid_argument("pseudo-label artifact: frame '" + frame_id + "' box " + std::to_string(i) + " is not finite");
      }
      put<double>(body, x);
    }
    put<float>(body, b.score);
    put<std::int32_t>(body, static_cast<std::int32_t>(b.cls));
  }
  body.append(reinterpret_cast<const char*>(gradient.data()), static_cast<std::size_t>(gradient.size()) * sizeof(float));
  if (body.size() > kMaxRecordBytes) throw std::invalid_argument("pseudo-label artifact: frame '" + frame_id + "' is over 1 GiB");

  const auto offset = static_cast<std::uint64_t>(out_.tellp());
  std::string head;
  put<std::uint32_t>(head, static_cast<std::uint32_t>(body.size()));
  put<std::uint32_t>(head, toda::data::waymo::crc32c(body));
  out_.write(head.data(), static_cast<std::streamsize>(head.size()));
  out_.write(body.data(), static_cast<std::streamsize>(body.size()));
  if (!out_) throw DatasetError(partial_ + ": write failed");
  offsets_[frame_id] = offset;
}

void PseudoLabelArtifactWriter::finish() {
  if (finished_) return;
  const auto index_offset = static_cast<std::uint64_t>(out_.tellp());
  std::string index;
  put<std::uint32_t>(index, static_cast<std::uint32_t>(offsets_.size()));
  for (const auto& [id, offset] : offsets_) {
    put_string(index, id);
    put<std::uint64_t>(index, offset);
  }
  put<std::uint64_t>(index, index_offset);
  index.append(kIndexMagic, sizeof kIndexMagic);
  out_.write(index.data(), static_cast<std::streamsize>(index.size()));
  out_.close();
  if (!out_) throw DatasetError(partial_ + ": write failed");
  toda::data::rename_durably(partial_, path_);  // minutes of teacher passes: keep them over a power loss
  finished_ = true;
}

PseudoLabelArtifactReader::PseudoLabelArtifactReader(std::string path) : path_(std::move(path)) {
  std::ifstream in(path_, std::ios::binary | std::ios::ate);
  if (!in) throw DatasetError(path_ + ": cannot open the pseudo-label artifact");
  const auto size = static_cast<std::uint64_t>(in.tellg());
  if (size < sizeof kMagic + 4 + 4 + 16) throw DatasetError(path_ + ": too short to be a pseudo-label artifact");
  const std::string magic = read_exact(in, 0, sizeof kMagic, path_, "the magic");
  if (magic != std::string(kMagic, sizeof kMagic)) throw DatasetError(path_ + ": not a pseudo-label artifact (bad magic)");
  const std::string len_bytes = read_exact(in, sizeof kMagic, 4, path_, "the header length");
  std::uint32_t header_len;
  std::memcpy(&header_len, len_bytes.data(), 4);
  if (header_len > size) throw DatasetError(path_ + ": header length past the end of the file");
  header_json_ = read_exact(in, sizeof kMagic + 4, header_len, path_, "the header");
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(header_json_);
  } catch (const nlohmann::json::exception&) {
    throw DatasetError(path_ + ": the header is not JSON");
  }
  if (!header.is_object() || header.value("format_version", 0) != kFormatVersion) {
    throw DatasetError(path_ + ": unsupported format_version (this build reads " + std::to_string(kFormatVersion) + ")");
  }

  const std::string footer = read_exact(in, size - 16, 16, path_, "the footer");
  if (footer.substr(8) != std::string(kIndexMagic, sizeof kIndexMagic)) {
    throw DatasetError(path_ + ": no index footer (the file is truncated or was never finished)");
  }
  std::uint64_t index_offset;
  std::memcpy(&index_offset, footer.data(), 8);
  if (index_offset < sizeof kMagic + 4 + header_len || index_offset > size - 16) {
    throw DatasetError(path_ + ": index offset out of range");
  }
  const std::string index = read_exact(in, index_offset, size - 16 - index_offset, path_, "the index");
  Cursor c(index, path_ + " (index)");
  const auto count = c.get<std::uint32_t>("the frame count");
  for (std::uint32_t i = 0; i < count; ++i) {
    std::string id = c.get_string("a frame id");
    const auto offset = c.get<std::uint64_t>("a record offset");
    if (offset >= index_offset) throw DatasetError(path_ + ": record offset of frame '" + id + "' out of range");
    offsets_[std::move(id)] = offset;
  }
  if (!c.at_end()) throw DatasetError(path_ + ": trailing bytes after the index");
}

std::vector<std::string> PseudoLabelArtifactReader::frame_ids() const {
  std::vector<std::string> ids;
  ids.reserve(offsets_.size());
  for (const auto& kv : offsets_) ids.push_back(kv.first);
  return ids;
}

PseudoLabelRecord PseudoLabelArtifactReader::read(const std::string& frame_id) const {
  const auto it = offsets_.find(frame_id);
  if (it == offsets_.end()) throw DatasetError(path_ + ": no pseudo-labels for frame '" + frame_id + "'");
  const std::string where = path_ + " frame '" + frame_id + "'";
  std::ifstream in(path_, std::ios::binary);
  if (!in) throw DatasetError(path_ + ": cannot open the pseudo-label artifact");
  const std::string head = read_exact(in, it->second, 8, where, "the record header");
  std::uint32_t body_len, crc;
  std::memcpy(&body_len, head.data(), 4);
  std::memcpy(&crc, head.data() + 4, 4);
  if (body_len > kMaxRecordBytes) throw DatasetError(where + ": record length is implausible");
  const std::string body = read_exact(in, it->second + 8, body_len, where, "the record");
  if (toda::data::waymo::crc32c(body) != crc) throw DatasetError(where + ": CRC mismatch (the file is corrupt)");

  Cursor c(body, where);
  PseudoLabelRecord r;
  r.frame_id = c.get_string("the frame id");
  if (r.frame_id != frame_id) throw DatasetError(where + ": the index points at frame '" + r.frame_id + "'");
  r.points_fingerprint = c.get<std::uint64_t>("the points fingerprint");
  const auto n = c.get<std::int64_t>("the point count");
  if (n < 0) throw DatasetError(where + ": negative point count");
  const auto num_boxes = c.get<std::uint32_t>("the box count");
  r.boxes.reserve(num_boxes);
  for (std::uint32_t i = 0; i < num_boxes; ++i) {
    Box3D b;
    double v[7];
    for (double& x : v) x = c.get<double>("a box");
    b.center = {v[0], v[1], v[2]};
    b.size = {v[3], v[4], v[5]};
    b.heading = v[6];
    b.score = c.get<float>("a box score");
    const auto cls = c.get<std::int32_t>("a box class");
    if (cls < 0 || cls > static_cast<std::int32_t>(toda::data::ObjectClass::kOther)) {
      throw DatasetError(where + ": box " + std::to_string(i) + " has an unknown class " + std::to_string(cls));
    }
    b.cls = static_cast<toda::data::ObjectClass>(cls);
    b.label = toda::data::to_string(b.cls);
    r.boxes.push_back(std::move(b));
  }
  r.gradient.resize(n, 3);
  c.get_bytes(r.gradient.data(), static_cast<std::size_t>(n) * 3 * sizeof(float), "the gradient");
  if (!c.at_end()) throw DatasetError(where + ": trailing bytes in the record");
  return r;
}

PseudoLabelRecord PseudoLabelArtifactReader::read_for(const toda::data::Frame& scan) const {
  PseudoLabelRecord r = read(scan.frame_id);
  if (r.gradient.rows() != scan.points.size() || r.points_fingerprint != points_fingerprint(scan.points)) {
    throw DatasetError(path_ + " frame '" + scan.frame_id +
                       "': the scan differs from the one the teacher pseudo-labelled (points changed)");
  }
  return r;
}

}  // namespace toda::augment
