#include "augment/data/waymo_tfrecord.h"

#include <spdlog/spdlog.h>

#include <cerrno>
#include <cinttypes>
#include <cstring>

#include "augment/data/dataset.h"
#include "augment/data/waymo_crc32c.h"

namespace toda::data::waymo {

namespace {

std::uint64_t load_le64(const unsigned char* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

std::uint32_t load_le32(const unsigned char* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}

void store_le64(std::uint64_t v, unsigned char* p) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}

void store_le32(std::uint32_t v, unsigned char* p) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<unsigned char>(v >> (8 * i));
}

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08" PRIx32, v);
  return buf;
}

[[noreturn]] void fail(const std::string& name, std::int64_t index, std::uint64_t offset,
                       const std::string& what) {
  throw DatasetError(name + ": record " + std::to_string(index) + " (byte offset " +
                     std::to_string(offset) + "): " + what);
}

// Checks a 12-byte header and returns the data length.
std::uint64_t check_header(const unsigned char* header, const std::string& name, std::int64_t index,
                           std::uint64_t offset) {
  const std::uint64_t length = load_le64(header);
  const std::uint32_t stored = load_le32(header + 8);
  const std::uint32_t computed = mask_crc32c(crc32c(header, 8));
  if (stored != computed)
    fail(name, index, offset,
         "length CRC mismatch (stored " + hex32(stored) + ", computed " + hex32(computed) +
             "; length field reads " + std::to_string(length) + ")");
  return length;
}

// Checks that a record of `length` data bytes starting at `offset` fits in
// `available` bytes of input, and in the record limit.
void check_fits(std::uint64_t length, std::uint64_t offset, std::uint64_t available,
                const std::string& name, std::int64_t index) {
  const std::uint64_t overhead = kTfRecordHeaderBytes + kTfRecordFooterBytes;
  const std::uint64_t room = available - offset;  // caller guarantees offset <= available
  if (room < overhead || length > room - overhead)
    fail(name, index, offset,
         "truncated record: the header announces " + std::to_string(length) + " data bytes (+" +
             std::to_string(overhead) + " framing bytes), but only " + std::to_string(room) + " bytes remain");
  if (length > kMaxTfRecordBytes)
    fail(name, index, offset,
         "record of " + std::to_string(length) + " data bytes, more than the " + std::to_string(kMaxTfRecordBytes) +
             " a record may have; not read");
}

void check_data_crc(const void* data, std::uint64_t length, const unsigned char* footer,
                    const std::string& name, std::int64_t index, std::uint64_t offset) {
  const std::uint32_t stored = load_le32(footer);
  const std::uint32_t computed = mask_crc32c(crc32c(data, static_cast<std::size_t>(length)));
  if (stored != computed)
    fail(name, index, offset,
         "data CRC mismatch (stored " + hex32(stored) + ", computed " + hex32(computed) + ", " +
             std::to_string(length) + " data bytes)");
}

bool seek(std::FILE* f, std::uint64_t offset) {
  return fseeko(f, static_cast<off_t>(offset), SEEK_SET) == 0;
}

}  // namespace

void append_tfrecord(std::string_view data, std::string* out) {
  unsigned char header[kTfRecordHeaderBytes];
  store_le64(data.size(), header);
  store_le32(mask_crc32c(crc32c(header, 8)), header + 8);
  unsigned char footer[kTfRecordFooterBytes];
  store_le32(mask_crc32c(crc32c(data)), footer);
  out->reserve(out->size() + sizeof header + data.size() + sizeof footer);
  out->append(reinterpret_cast<const char*>(header), sizeof header);
  out->append(data.data(), data.size());
  out->append(reinterpret_cast<const char*>(footer), sizeof footer);
}

std::vector<std::string_view> parse_tfrecords(std::string_view bytes, const std::string& name) {
  std::vector<std::string_view> records;
  const auto* base = reinterpret_cast<const unsigned char*>(bytes.data());
  std::uint64_t offset = 0;
  for (std::int64_t index = 0; offset < bytes.size(); ++index) {
    const std::uint64_t room = bytes.size() - offset;
    if (room < kTfRecordHeaderBytes)
      fail(name, index, offset,
           "truncated header (" + std::to_string(room) + " of " + std::to_string(kTfRecordHeaderBytes) +
               " bytes)");
    const std::uint64_t length = check_header(base + offset, name, index, offset);
    check_fits(length, offset, bytes.size(), name, index);
    const unsigned char* data = base + offset + kTfRecordHeaderBytes;
    check_data_crc(data, length, data + length, name, index, offset);
    records.emplace_back(reinterpret_cast<const char*>(data), static_cast<std::size_t>(length));
    offset += kTfRecordHeaderBytes + length + kTfRecordFooterBytes;
  }
  return records;
}

// ---------------------------------------------------------------- reader

TfRecordReader::TfRecordReader(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) throw DatasetError(path + ": cannot open: " + std::strerror(errno));
  if (fseeko(file_, 0, SEEK_END) != 0) {
    const int err = errno;
    std::fclose(file_);
    file_ = nullptr;
    throw DatasetError(path + ": cannot seek: " + std::strerror(err));
  }
  file_size_ = static_cast<std::uint64_t>(ftello(file_));
}

TfRecordReader::~TfRecordReader() {
  if (file_) std::fclose(file_);
}

void TfRecordReader::read_exact(std::uint64_t offset, void* out, std::size_t size, std::int64_t index,
                                const char* what) {
  if (!seek(file_, offset)) fail(path_, index, offset, std::string("cannot seek: ") + std::strerror(errno));
  const std::size_t got = std::fread(out, 1, size, file_);
  if (got != size)
    fail(path_, index, offset,
         std::string(std::ferror(file_) ? "read error in " : "truncated ") + what + " (read " +
             std::to_string(got) + " of " + std::to_string(size) + " bytes)");
}

bool TfRecordReader::next_location(TfRecordLocation* location) {
  if (position_ >= file_size_) return false;
  const std::int64_t index = next_index_;
  const std::uint64_t room = file_size_ - position_;
  if (room < kTfRecordHeaderBytes)
    fail(path_, index, position_,
         "truncated header (" + std::to_string(room) + " of " + std::to_string(kTfRecordHeaderBytes) +
             " bytes)");
  unsigned char header[kTfRecordHeaderBytes];
  read_exact(position_, header, sizeof header, index, "header");
  const std::uint64_t length = check_header(header, path_, index, position_);
  check_fits(length, position_, file_size_, path_, index);
  location->index = index;
  location->offset = position_;
  location->length = length;
  position_ += kTfRecordHeaderBytes + length + kTfRecordFooterBytes;
  ++next_index_;
  return true;
}

bool TfRecordReader::next(std::string* data, TfRecordLocation* location) {
  TfRecordLocation here;
  if (!next_location(&here)) return false;
  read(here, data);
  if (location) *location = here;
  return true;
}

void TfRecordReader::read(const TfRecordLocation& location, std::string* data) {
  if (location.offset > file_size_) fail(path_, location.index, location.offset, "offset past the end of the file");
  unsigned char header[kTfRecordHeaderBytes];
  read_exact(location.offset, header, sizeof header, location.index, "header");
  const std::uint64_t length = check_header(header, path_, location.index, location.offset);
  if (length != location.length)
    fail(path_, location.index, location.offset,
         "length " + std::to_string(length) + " differs from the indexed " + std::to_string(location.length) +
             " (file changed since it was indexed?)");
  check_fits(length, location.offset, file_size_, path_, location.index);
  data->resize(static_cast<std::size_t>(length));
  unsigned char footer[kTfRecordFooterBytes];
  const std::size_t got = length ? std::fread(&(*data)[0], 1, data->size(), file_) : 0;
  if (got != length || std::fread(footer, 1, sizeof footer, file_) != sizeof footer) {
    data->clear();
    fail(path_, location.index, location.offset, "truncated data (the file shrank while reading?)");
  }
  try {
    check_data_crc(data->data(), length, footer, path_, location.index, location.offset);
  } catch (...) {
    data->clear();
    throw;
  }
}

void TfRecordReader::read_prefix(const TfRecordLocation& location, std::size_t max_bytes, std::string* data) {
  const std::size_t n = location.length < max_bytes ? static_cast<std::size_t>(location.length) : max_bytes;
  data->resize(n);
  if (n > 0) read_exact(location.offset + kTfRecordHeaderBytes, &(*data)[0], n, location.index, "data");
}

// ---------------------------------------------------------------- writer

TfRecordWriter::TfRecordWriter(const std::string& path, bool append) : path_(path) {
  file_ = std::fopen(path.c_str(), append ? "ab" : "wb");
  if (!file_) throw DatasetError(path + ": cannot open for writing: " + std::strerror(errno));
  if (append && fseeko(file_, 0, SEEK_END) == 0) offset_ = static_cast<std::uint64_t>(ftello(file_));
}

TfRecordWriter::~TfRecordWriter() {
  if (!file_) return;
  try {
    close();
  } catch (const DatasetError& e) {
    spdlog::error("{}", e.what());
  }
}

void TfRecordWriter::write(std::string_view data) {
  if (!file_) fail(path_, records_, offset_, "write after close");
  unsigned char header[kTfRecordHeaderBytes];
  store_le64(data.size(), header);
  store_le32(mask_crc32c(crc32c(header, 8)), header + 8);
  unsigned char footer[kTfRecordFooterBytes];
  store_le32(mask_crc32c(crc32c(data)), footer);
  if (std::fwrite(header, 1, sizeof header, file_) != sizeof header ||
      (!data.empty() && std::fwrite(data.data(), 1, data.size(), file_) != data.size()) ||
      std::fwrite(footer, 1, sizeof footer, file_) != sizeof footer)
    fail(path_, records_, offset_, std::string("write failed: ") + std::strerror(errno));
  offset_ += sizeof header + data.size() + sizeof footer;
  ++records_;
}

void TfRecordWriter::close() {
  if (!file_) return;
  std::FILE* f = file_;
  file_ = nullptr;
  const bool flushed = std::fflush(f) == 0;
  const int err = errno;
  const bool closed = std::fclose(f) == 0;
  if (!flushed || !closed)
    throw DatasetError(path_ + ": closing after " + std::to_string(records_) +
                       " records failed: " + std::strerror(flushed ? errno : err));
}

}  // namespace toda::data::waymo
