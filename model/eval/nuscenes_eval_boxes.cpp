#include "model/eval/nuscenes_eval_boxes.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <system_error>
#include <utility>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_categories.h"
#include "augment/data/nuscenes_file_io.h"
#include "augment/data/nuscenes_json_fields.h"

namespace toda::eval::nuscenes {

namespace {

using data::DatasetError;
using data::nuscenes::quote_for_error;
using json = nlohmann::json;
using ordered_json = nlohmann::ordered_json;

enum Field : int {
  kSampleToken,
  kTranslation,
  kSize,
  kRotation,
  kVelocity,
  kEgoTranslation,
  kNumPts,
  kDetectionName,
  kDetectionScore,
  kAttributeName,
  kNumFields,
  kUnknown = kNumFields
};
constexpr const char* kFieldNames[kNumFields] = {"sample_token",    "translation",     "size",    "rotation",
                                                 "velocity",        "ego_translation", "num_pts", "detection_name",
                                                 "detection_score", "attribute_name"};
constexpr int kArrayLength[kNumFields] = {0, 3, 3, 4, 2, 3, 0, 0, 0, 0};
constexpr unsigned kRequired = (1u << kSampleToken) | (1u << kTranslation) | (1u << kSize) | (1u << kRotation) |
                               (1u << kVelocity) | (1u << kDetectionName) | (1u << kAttributeName);

Field field_of(std::string_view key) {
  for (int f = 0; f < kNumFields; ++f)
    if (key == kFieldNames[f]) return static_cast<Field>(f);
  return kUnknown;
}

// The first problem check_eval_box finds: the key and what is wrong.
std::optional<std::pair<const char*, std::string>> eval_box_problem(const EvalBox& box) {
  using Problem = std::pair<const char*, std::string>;
  if (!data::nuscenes::is_detection_name(box.detection_name))
    return Problem{"detection_name", "unknown detection name " + quote_for_error(box.detection_name)};
  if (!box.attribute_name.empty() && !data::nuscenes::is_detection_attribute(box.attribute_name))
    return Problem{"attribute_name", "unknown attribute name " + quote_for_error(box.attribute_name)};
  if (!box.translation.allFinite()) return Problem{"translation", "not finite"};
  if (!box.size.allFinite() || !(box.size.array() > 0).all())
    return Problem{"size", "every size must be finite and positive"};
  if (!box.rotation.allFinite() || !(box.rotation.norm() > 0))
    return Problem{"rotation", "not a finite, non-zero quaternion"};
  if (std::isinf(box.velocity[0]) || std::isinf(box.velocity[1]))
    return Problem{"velocity", "infinite (NaN marks an unknown velocity)"};
  if (box.ego_translation && !box.ego_translation->allFinite()) return Problem{"ego_translation", "not finite"};
  if (box.num_pts < -1) return Problem{"num_pts", "must be -1 (unknown) or a non-negative count"};
  if (!std::isfinite(box.detection_score)) return Problem{"detection_score", "not finite"};
  return std::nullopt;
}

// A JSON reader specialised for this layout: one pass over the bytes, no
// allocation per number (std::from_chars, correctly rounded like Python's
// float()), string views where no escape needs decoding. nlohmann's
// general parser reads these files at a fifth of the speed; it still
// parses the small "meta" object.
class Reader {
 public:
  Reader(std::string_view text, const std::string& source)
      : begin_(text.data()), p_(text.data()), end_(text.data() + text.size()), source_(source) {}

  [[noreturn]] void fail(const std::string& what) const {
    long line = 1, column = 1;
    for (const char* c = begin_; c < p_; ++c) {
      if (*c == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    throw DatasetError(source_ + ": invalid JSON at line " + std::to_string(line) + ", column " +
                       std::to_string(column) + ": " + what);
  }

  void skip_ws() {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\n' || *p_ == '\r' || *p_ == '\t')) ++p_;
  }
  // The next significant character, or 0 at the end.
  char peek() {
    skip_ws();
    return p_ < end_ ? *p_ : '\0';
  }
  bool consume(char c) {
    if (peek() != c) return false;
    ++p_;
    return true;
  }
  void expect(char c) {
    if (!consume(c)) fail(std::string("expected '") + c + "', got " + describe_next());
  }
  bool at_end() { return peek() == '\0'; }

  // What the next value is, for messages: "an object", "a string", ...
  std::string describe_next() {
    switch (peek()) {
      case '{':
        return "an object";
      case '[':
        return "an array";
      case '"':
        return "a string";
      case 't':
      case 'f':
        return "a boolean";
      case 'n':
        return "null";
      case 'N':
        return "NaN";
      case '\0':
        return "the end of the file";
      default: {
        const char c = *p_;
        if (c == '-' || c == 'I' || (c >= '0' && c <= '9')) return is_integer_ahead() ? "an integer" : "a number";
        return std::string("'") + c + "'";
      }
    }
  }

  // A string value; `scratch` holds it when escapes had to be decoded.
  std::string_view string(std::string& scratch) {
    if (peek() != '"') fail("expected a string, got " + describe_next());
    const char* start = ++p_;
    while (p_ < end_ && *p_ != '"' && *p_ != '\\' && static_cast<unsigned char>(*p_) >= 0x20 &&
           static_cast<unsigned char>(*p_) < 0x80)
      ++p_;
    if (p_ < end_ && *p_ == '"') return std::string_view(start, static_cast<std::size_t>(p_++ - start));
    scratch.assign(start, p_);
    decode_rest(scratch);
    return scratch;
  }

  // A number (JSON grammar, plus Python's NaN, Infinity and -Infinity).
  // `integer` is set when the token has no fraction and no exponent.
  double number(std::optional<std::int64_t>* integer = nullptr) {
    if (integer) integer->reset();
    skip_ws();
    if (literal("NaN")) return std::numeric_limits<double>::quiet_NaN();
    if (literal("Infinity")) return std::numeric_limits<double>::infinity();
    if (literal("-Infinity")) return -std::numeric_limits<double>::infinity();
    const char* start = p_;
    const char* q = p_;
    if (q < end_ && *q == '-') ++q;
    if (q >= end_ || !(*q >= '0' && *q <= '9')) fail("expected a number, got " + describe_next());
    if (*q == '0') {
      ++q;
    } else {
      while (q < end_ && *q >= '0' && *q <= '9') ++q;
    }
    bool is_integer = true;
    if (q < end_ && *q == '.') {
      is_integer = false;
      ++q;
      if (q >= end_ || !(*q >= '0' && *q <= '9')) fail_at(q, "a digit must follow the decimal point");
      while (q < end_ && *q >= '0' && *q <= '9') ++q;
    }
    if (q < end_ && (*q == 'e' || *q == 'E')) {
      is_integer = false;
      ++q;
      if (q < end_ && (*q == '+' || *q == '-')) ++q;
      if (q >= end_ || !(*q >= '0' && *q <= '9')) fail_at(q, "a digit must follow the exponent");
      while (q < end_ && *q >= '0' && *q <= '9') ++q;
    }
    double value = 0;
    const auto parsed = std::from_chars(start, q, value);
    if (parsed.ec == std::errc::result_out_of_range) {
      // Beyond double's range: inf or 0 as Python's float() (and strtod) give.
      value = std::strtod(std::string(start, q).c_str(), nullptr);
    } else if (parsed.ec != std::errc() || parsed.ptr != q) {
      fail("malformed number");
    }
    if (integer && is_integer) {
      std::int64_t i = 0;
      const auto r = std::from_chars(start, q, i);
      if (r.ec == std::errc() && r.ptr == q) *integer = i;
    }
    p_ = q;
    return value;
  }
  bool number_ahead() {
    const char c = peek();
    return c == '-' || c == 'N' || c == 'I' || (c >= '0' && c <= '9');
  }
  bool null_ahead() { return peek() == 'n'; }
  void null_value() {
    skip_ws();
    if (!literal("null")) fail("expected null, got " + describe_next());
  }

  // Skips any value; returns the bytes it spanned.
  std::string_view skip_value(int depth = 0) {
    if (depth > 64) fail("values nested deeper than 64 levels");
    skip_ws();
    const char* start = p_;
    std::string scratch;
    switch (peek()) {
      case '{':
        ++p_;
        if (!consume('}')) {
          do {
            string(scratch);
            expect(':');
            skip_value(depth + 1);
          } while (consume(','));
          expect('}');
        }
        break;
      case '[':
        ++p_;
        if (!consume(']')) {
          do skip_value(depth + 1);
          while (consume(','));
          expect(']');
        }
        break;
      case '"':
        string(scratch);
        break;
      case 't':
        if (!literal("true")) fail("malformed literal");
        break;
      case 'f':
        if (!literal("false")) fail("malformed literal");
        break;
      case 'n':
        null_value();
        break;
      default:
        number();
        break;
    }
    return std::string_view(start, static_cast<std::size_t>(p_ - start));
  }

 private:
  bool literal(std::string_view word) {
    if (static_cast<std::size_t>(end_ - p_) < word.size() || std::string_view(p_, word.size()) != word) return false;
    const char* after = p_ + word.size();
    if (after < end_ &&
        ((*after >= 'a' && *after <= 'z') || (*after >= 'A' && *after <= 'Z') || (*after >= '0' && *after <= '9')))
      return false;
    p_ = after;
    return true;
  }
  bool is_integer_ahead() const {
    const char* q = p_;
    if (q < end_ && *q == '-') ++q;
    while (q < end_ && *q >= '0' && *q <= '9') ++q;
    return !(q < end_ && (*q == '.' || *q == 'e' || *q == 'E' || *q == 'I'));
  }
  [[noreturn]] void fail_at(const char* at, const std::string& what) {
    p_ = at;
    fail(what);
  }
  static int hex_digit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  }
  unsigned hex4() {
    if (end_ - p_ < 4) fail("a \\u escape needs four hex digits");
    unsigned v = 0;
    for (int i = 0; i < 4; ++i) {
      const int d = hex_digit(p_[i]);
      if (d < 0) fail("a \\u escape needs four hex digits");
      v = v * 16 + static_cast<unsigned>(d);
    }
    p_ += 4;
    return v;
  }
  static void append_utf8(std::string& out, unsigned cp) {
    if (cp < 0x80) {
      out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      out += static_cast<char>(0xC0 | (cp >> 6));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      out += static_cast<char>(0xE0 | (cp >> 12));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      out += static_cast<char>(0xF0 | (cp >> 18));
      out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }
  // The rest of a string from p_ (after the part already in `out`), with
  // escapes decoded and UTF-8 checked; leaves p_ after the closing quote.
  void decode_rest(std::string& out) {
    while (true) {
      if (p_ >= end_) fail("unterminated string");
      const unsigned char c = static_cast<unsigned char>(*p_);
      if (c == '"') {
        ++p_;
        return;
      }
      if (c < 0x20) fail("control character in a string");
      if (c == '\\') {
        if (++p_ >= end_) fail("unterminated string");
        const char e = *p_++;
        switch (e) {
          case '"':
            out += '"';
            break;
          case '\\':
            out += '\\';
            break;
          case '/':
            out += '/';
            break;
          case 'b':
            out += '\b';
            break;
          case 'f':
            out += '\f';
            break;
          case 'n':
            out += '\n';
            break;
          case 'r':
            out += '\r';
            break;
          case 't':
            out += '\t';
            break;
          case 'u': {
            unsigned cp = hex4();
            if (cp >= 0xD800 && cp <= 0xDBFF) {
              if (end_ - p_ < 2 || p_[0] != '\\' || p_[1] != 'u') fail("unpaired surrogate in a \\u escape");
              p_ += 2;
              const unsigned low = hex4();
              if (low < 0xDC00 || low > 0xDFFF) fail("unpaired surrogate in a \\u escape");
              cp = 0x10000 + ((cp - 0xD800) << 10) + (low - 0xDC00);
            } else if (cp >= 0xDC00 && cp <= 0xDFFF) {
              fail("unpaired surrogate in a \\u escape");
            }
            append_utf8(out, cp);
            break;
          }
          default:
            fail(std::string("invalid escape \\") + e);
        }
        continue;
      }
      if (c < 0x80) {
        out += static_cast<char>(c);
        ++p_;
        continue;
      }
      // A multi-byte UTF-8 sequence: check its shape.
      const int len = c >= 0xF0 && c <= 0xF4 ? 4 : c >= 0xE0 ? 3 : c >= 0xC2 && c < 0xE0 ? 2 : 0;
      if (len == 0 || end_ - p_ < len) fail("invalid UTF-8 in a string");
      for (int i = 1; i < len; ++i)
        if ((static_cast<unsigned char>(p_[i]) & 0xC0) != 0x80) fail("invalid UTF-8 in a string");
      out.append(p_, static_cast<std::size_t>(len));
      p_ += len;
    }
  }

  const char* begin_;
  const char* p_;
  const char* end_;
  const std::string& source_;
};

std::string expected_for(Field f) {
  if (kArrayLength[f] > 0) return "an array of " + std::to_string(kArrayLength[f]) + " numbers";
  if (f == kNumPts) return "an integer";
  if (f == kDetectionScore) return "a number";
  return "a string";
}

class BoxParser {
 public:
  BoxParser(Reader& r, const std::string& source, EvalBoxes& out) : r_(r), source_(source), out_(out) {}

  void parse() {
    if (r_.peek() != '{') throw DatasetError(source_ + ": top level: expected an object, got " + r_.describe_next());
    r_.expect('{');
    bool saw_meta = false, saw_results = false;
    if (!r_.consume('}')) {
      do {
        const std::string key(r_.string(scratch_));
        r_.expect(':');
        if (key == "meta" || key == "results") {
          bool& seen = key == "meta" ? saw_meta : saw_results;
          if (seen) throw DatasetError(source_ + ": key '" + key + "' appears twice");
          seen = true;
          if (r_.peek() != '{')
            throw DatasetError(source_ + ": key '" + key + "': expected an object, got " + r_.describe_next());
          if (key == "meta") {
            const std::string_view text = r_.skip_value();
            try {
              out_.meta = ordered_json::parse(text.begin(), text.end());
            } catch (const json::exception& e) {
              throw DatasetError(source_ + ": key 'meta': " + e.what());
            }
          } else {
            results();
          }
        } else {
          r_.skip_value();
        }
      } while (r_.consume(','));
      r_.expect('}');
    }
    if (!r_.at_end()) r_.fail("unexpected text after the top-level object");
    if (!saw_results) throw DatasetError(source_ + ": key 'results': missing");
  }

 private:
  std::string where(std::size_t index) const { return box_location(source_, sample_key_, index); }
  [[noreturn]] void fail_field(std::size_t index, Field f, const std::string& problem) const {
    throw DatasetError(where(index) + ": key '" + kFieldNames[f] + "': " + problem);
  }

  void results() {
    r_.expect('{');
    if (r_.consume('}')) return;
    do {
      sample_key_ = std::string(r_.string(scratch_));
      r_.expect(':');
      if (out_.find(sample_key_))
        throw DatasetError(source_ + ": results: sample token " + quote_for_error(sample_key_) + " appears twice");
      if (r_.peek() != '[')
        throw DatasetError(source_ + ": results[" + quote_for_error(sample_key_) +
                           "]: expected an array of boxes, got " + r_.describe_next());
      r_.expect('[');
      std::vector<EvalBox> boxes;
      if (!r_.consume(']')) {
        do {
          if (r_.peek() != '{')
            throw DatasetError(where(boxes.size()) + ": expected an object, got " + r_.describe_next());
          boxes.push_back(box(boxes.size()));
        } while (r_.consume(','));
        r_.expect(']');
      }
      out_.add_boxes(sample_key_, std::move(boxes));
    } while (r_.consume(','));
    r_.expect('}');
  }

  EvalBox box(std::size_t index) {
    EvalBox b;
    unsigned seen = 0;
    r_.expect('{');
    if (!r_.consume('}')) {
      do {
        const Field f = field_of(r_.string(scratch_));
        r_.expect(':');
        if (f == kUnknown) {
          r_.skip_value();
          continue;
        }
        if (seen & (1u << f)) fail_field(index, f, "appears twice");
        seen |= 1u << f;
        value(b, f, index);
      } while (r_.consume(','));
      r_.expect('}');
    }
    if (const unsigned missing = kRequired & ~seen)
      for (int f = 0; f < kNumFields; ++f)
        if (missing & (1u << f)) throw DatasetError(where(index) + ": key '" + kFieldNames[f] + "': missing");
    if (b.sample_token != sample_key_)
      throw DatasetError(where(index) + ": key 'sample_token': " + quote_for_error(b.sample_token) +
                         " differs from the sample token it is listed under");
    if (const auto problem = eval_box_problem(b))  // the message is built only on failure
      throw DatasetError(where(index) + ": key '" + problem->first + "': " + problem->second);
    return b;
  }

  void value(EvalBox& b, Field f, std::size_t index) {
    const auto wrong = [&] { fail_field(index, f, "expected " + expected_for(f) + ", got " + r_.describe_next()); };
    switch (f) {
      case kSampleToken:
      case kDetectionName:
      case kAttributeName: {
        if (r_.peek() != '"') wrong();
        std::string& target = f == kSampleToken     ? b.sample_token
                              : f == kDetectionName ? b.detection_name
                                                    : b.attribute_name;
        target = r_.string(scratch_);
        return;
      }
      case kNumPts: {
        if (!r_.number_ahead()) wrong();
        std::optional<std::int64_t> integer;
        r_.number(&integer);
        if (!integer) fail_field(index, f, "expected an integer, got a number");
        if (*integer < -1 || *integer > std::numeric_limits<int>::max())
          fail_field(index, f, "must be -1 (unknown) or a non-negative count");
        b.num_pts = static_cast<int>(*integer);
        return;
      }
      case kDetectionScore:
        if (!r_.number_ahead()) wrong();
        b.detection_score = r_.number();
        return;
      default:
        break;
    }
    // The number arrays.
    if (r_.peek() != '[') wrong();
    r_.expect('[');
    double values[4] = {0, 0, 0, 0};
    int n = 0;
    if (!r_.consume(']')) {
      do {
        double v;
        if (r_.number_ahead()) {
          v = r_.number();
          if (std::isnan(v) && f != kVelocity) fail_field(index, f, "NaN is allowed only in velocity");
        } else if (r_.null_ahead() && f == kVelocity) {
          r_.null_value();
          v = std::numeric_limits<double>::quiet_NaN();
        } else {
          fail_field(index, f, "expected " + expected_for(f) + ", got an array holding " + r_.describe_next());
        }
        if (n < 4) values[n] = v;
        ++n;
      } while (r_.consume(','));
      r_.expect(']');
    }
    if (n != kArrayLength[f])
      fail_field(index, f, "expected " + expected_for(f) + ", got an array of " + std::to_string(n));
    switch (f) {
      case kTranslation:
        b.translation = Eigen::Vector3d(values[0], values[1], values[2]);
        break;
      case kSize:
        b.size = Eigen::Vector3d(values[0], values[1], values[2]);
        break;
      case kRotation:
        b.rotation = Eigen::Vector4d(values[0], values[1], values[2], values[3]);
        break;
      case kVelocity:
        b.velocity = Eigen::Vector2d(values[0], values[1]);
        break;
      case kEgoTranslation:
        b.ego_translation = Eigen::Vector3d(values[0], values[1], values[2]);
        break;
      default:
        break;
    }
  }

  Reader& r_;
  const std::string& source_;
  EvalBoxes& out_;
  std::string sample_key_;
  std::string scratch_;
};

void append_number(std::string& out, double v) {
  if (std::isnan(v)) {
    out += "NaN";
  } else {
    out += json(v).dump();
  }
}

template <typename Vec>
void append_numbers(std::string& out, const Vec& v) {
  out += '[';
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) out += ", ";
    append_number(out, v[i]);
  }
  out += ']';
}

bool same_number(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

}  // namespace

double EvalBox::ego_dist() const {
  if (!ego_translation) throw std::logic_error("EvalBox::ego_dist: ego_translation is not set");
  return std::sqrt((*ego_translation)[0] * (*ego_translation)[0] + (*ego_translation)[1] * (*ego_translation)[1]);
}

bool operator==(const EvalBox& a, const EvalBox& b) {
  return a.sample_token == b.sample_token && a.translation == b.translation && a.size == b.size &&
         a.rotation == b.rotation && same_number(a.velocity[0], b.velocity[0]) &&
         same_number(a.velocity[1], b.velocity[1]) && a.ego_translation == b.ego_translation &&
         a.num_pts == b.num_pts && a.detection_name == b.detection_name && a.detection_score == b.detection_score &&
         a.attribute_name == b.attribute_name;
}

std::size_t EvalBoxes::num_boxes() const {
  std::size_t n = 0;
  for (const auto& b : boxes_) n += b.size();
  return n;
}

std::optional<std::size_t> EvalBoxes::find(std::string_view sample_token) const {
  const auto it = index_.find(std::string(sample_token));
  if (it == index_.end()) return std::nullopt;
  return it->second;
}

void EvalBoxes::add_boxes(const std::string& sample_token, std::vector<EvalBox> boxes) {
  auto [it, inserted] = index_.emplace(sample_token, tokens_.size());
  if (inserted) {
    tokens_.push_back(sample_token);
    boxes_.emplace_back();
  }
  auto& target = boxes_[it->second];
  if (target.empty()) {
    target = std::move(boxes);
  } else {
    for (auto& b : boxes) target.push_back(std::move(b));
  }
}

bool operator==(const EvalBoxes& a, const EvalBoxes& b) {
  if (a.sample_tokens() != b.sample_tokens()) return false;
  for (std::size_t i = 0; i < a.num_samples(); ++i)
    if (a.boxes(i) != b.boxes(i)) return false;
  return true;
}

std::string box_location(const std::string& source, std::string_view sample_token, std::size_t index) {
  return source + ": results[" + quote_for_error(sample_token) + "][" + std::to_string(index) + "]";
}

void check_eval_box(const EvalBox& box, const std::string& where) {
  if (const auto problem = eval_box_problem(box))
    throw DatasetError(where + ": key '" + problem->first + "': " + problem->second);
}

EvalBoxes eval_boxes_from_results(const data::nuscenes::Results& results, const std::string& source) {
  EvalBoxes out;
  out.source = source;
  const auto& m = results.meta;
  out.meta = ordered_json{{"use_camera", m.use_camera},
                          {"use_lidar", m.use_lidar},
                          {"use_radar", m.use_radar},
                          {"use_map", m.use_map},
                          {"use_external", m.use_external}};
  for (const auto& [token, detections] : results.detections) {
    std::vector<EvalBox> boxes;
    boxes.reserve(detections.size());
    for (const auto& d : detections) {
      EvalBox b;
      b.sample_token = d.sample_token;
      b.translation = d.box.translation;
      b.size = d.box.size;
      b.rotation = Eigen::Vector4d(d.box.rotation.w(), d.box.rotation.x(), d.box.rotation.y(), d.box.rotation.z());
      b.velocity = d.velocity;
      b.ego_translation = d.ego_translation;
      b.num_pts = d.num_pts.value_or(-1);
      b.detection_name = d.detection_name;
      b.detection_score = d.detection_score;
      b.attribute_name = d.attribute_name;
      check_eval_box(b, box_location(source, token, boxes.size()));
      boxes.push_back(std::move(b));
    }
    out.add_boxes(token, std::move(boxes));
  }
  return out;
}

EvalBoxes parse_eval_boxes(std::string_view json_text, const std::string& source) {
  EvalBoxes out;
  out.source = source;
  Reader reader(json_text, source);
  BoxParser(reader, source, out).parse();
  return out;
}

EvalBoxes read_eval_boxes(const std::string& path) {
  return parse_eval_boxes(data::nuscenes::read_file_bytes(path), path);
}

std::string serialise_eval_boxes(const EvalBoxes& boxes) {
  std::string out = "{";
  if (!boxes.meta.is_null()) out += "\"meta\": " + boxes.meta.dump() + ",\n";
  out += "\"results\": {";
  for (std::size_t s = 0; s < boxes.num_samples(); ++s) {
    const std::string& token = boxes.sample_tokens()[s];
    out += s ? ",\n" : "\n";
    out += json(token).dump() + ": [";
    const auto& list = boxes.boxes(s);
    for (std::size_t i = 0; i < list.size(); ++i) {
      const EvalBox& b = list[i];
      check_eval_box(b, box_location("serialise_eval_boxes", token, i));
      out += i ? ",\n  {" : "\n  {";
      out += "\"sample_token\": " + json(b.sample_token).dump();
      out += ", \"translation\": ";
      append_numbers(out, b.translation);
      out += ", \"size\": ";
      append_numbers(out, b.size);
      out += ", \"rotation\": ";
      append_numbers(out, b.rotation);
      out += ", \"velocity\": ";
      append_numbers(out, b.velocity);
      if (b.ego_translation) {
        out += ", \"ego_translation\": ";
        append_numbers(out, *b.ego_translation);
      }
      out += ", \"num_pts\": " + std::to_string(b.num_pts);
      out += ", \"detection_name\": " + json(b.detection_name).dump();
      out += ", \"detection_score\": ";
      // Always a JSON float: the devkit asserts type(detection_score) == float.
      const std::string score = json(b.detection_score).dump();
      out += score;
      if (score.find_first_of(".eE") == std::string::npos) out += ".0";
      out += ", \"attribute_name\": " + json(b.attribute_name).dump() + "}";
    }
    out += "]";
  }
  out += "\n}}\n";
  return out;
}

void write_eval_boxes(const std::string& path, const EvalBoxes& boxes) {
  data::nuscenes::write_file_bytes(path, serialise_eval_boxes(boxes));
}

}  // namespace toda::eval::nuscenes
