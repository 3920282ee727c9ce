#include "augment/data/nuscenes_tables.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <tuple>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_file_io.h"
#include "augment/data/nuscenes_json_fields.h"

namespace toda::data::nuscenes {

namespace {

using json = nlohmann::json;
using ordered_json = nlohmann::ordered_json;

// Records are objects at depth 1 whose values nest at most this deep
// (camera_intrinsic's rows are at depth 3).
constexpr int kMaxDepth = 4;
// "<source>: record <index> (token '<token>')": names a record in errors.
std::string record_where(const json& record, const std::string& source, std::size_t index) {
  std::string where = source + ": record " + std::to_string(index);
  if (record.is_object()) {
    const auto token = record.find("token");
    if (token != record.end() && token->is_string())
      where += " (token " + quote_for_error(token->get_ref<const std::string&>()) + ")";
  }
  return where;
}

// ---- reading one record of each table ----

void read(const JsonFields& r, Attribute& a) {
  a.token = r.token("token");
  a.name = r.string("name");
  a.description = r.string("description");
}

void read(const JsonFields& r, CalibratedSensor& c) {
  c.token = r.token("token");
  c.sensor_token = r.token("sensor_token");
  c.translation = r.vector3("translation");
  c.rotation = r.rotation("rotation");
  c.camera_intrinsic = r.intrinsic("camera_intrinsic");
}

void read(const JsonFields& r, Category& c) {
  c.token = r.token("token");
  c.name = r.string("name");
  c.description = r.string("description");
  if (r.has("index")) c.index = r.integer("index");
}

void read(const JsonFields& r, EgoPose& e) {
  e.token = r.token("token");
  e.translation = r.vector3("translation");
  e.rotation = r.rotation("rotation");
  e.timestamp = r.int64("timestamp");
}

void read(const JsonFields& r, Instance& i) {
  i.token = r.token("token");
  i.category_token = r.token("category_token");
  i.nbr_annotations = r.count("nbr_annotations");
  i.first_annotation_token = r.token("first_annotation_token");
  i.last_annotation_token = r.token("last_annotation_token");
}

void read(const JsonFields& r, Log& l) {
  l.token = r.token("token");
  l.logfile = r.string("logfile");
  l.vehicle = r.string("vehicle");
  l.date_captured = r.string("date_captured");
  l.location = r.string("location");
}

void read(const JsonFields& r, Map& m) {
  m.token = r.token("token");
  m.log_tokens = r.token_list("log_tokens");
  m.category = r.string("category");
  m.filename = r.string("filename");
}

void read(const JsonFields& r, Sample& s) {
  s.token = r.token("token");
  s.timestamp = r.int64("timestamp");
  s.scene_token = r.token("scene_token");
  s.next = r.string("next");
  s.prev = r.string("prev");
}

void read(const JsonFields& r, SampleAnnotation& a) {
  a.token = r.token("token");
  a.sample_token = r.token("sample_token");
  a.instance_token = r.token("instance_token");
  a.attribute_tokens = r.token_list("attribute_tokens");
  a.visibility_token = r.string("visibility_token");
  a.translation = r.vector3("translation");
  a.size = r.size3("size");
  a.rotation = r.rotation("rotation");
  a.num_lidar_pts = r.count("num_lidar_pts");
  a.num_radar_pts = r.count("num_radar_pts");
  a.next = r.string("next");
  a.prev = r.string("prev");
}

void read(const JsonFields& r, SampleData& d) {
  d.token = r.token("token");
  d.sample_token = r.token("sample_token");
  d.ego_pose_token = r.token("ego_pose_token");
  d.calibrated_sensor_token = r.token("calibrated_sensor_token");
  d.filename = r.string("filename");
  d.fileformat = r.string("fileformat");
  d.width = r.count("width");
  d.height = r.count("height");
  d.timestamp = r.int64("timestamp");
  d.is_key_frame = r.boolean("is_key_frame");
  d.next = r.string("next");
  d.prev = r.string("prev");
}

void read(const JsonFields& r, Scene& s) {
  s.token = r.token("token");
  s.name = r.string("name");
  s.description = r.string("description");
  s.log_token = r.token("log_token");
  s.nbr_samples = r.count("nbr_samples");
  s.first_sample_token = r.token("first_sample_token");
  s.last_sample_token = r.token("last_sample_token");
}

void read(const JsonFields& r, Sensor& s) {
  s.token = r.token("token");
  s.channel = r.string("channel");
  s.modality = r.string("modality");
  if (s.modality != "camera" && s.modality != "lidar" && s.modality != "radar")
    r.fail("modality", "expected camera, lidar or radar, got " + quote_for_error(s.modality));
}

void read(const JsonFields& r, Visibility& v) {
  v.token = r.token("token");
  v.level = r.string("level");
  v.description = r.string("description");
}

// ---- writing one record of each table ----

// Names the record being written in errors.
class RecordWriter {
 public:
  RecordWriter(const char* table, std::size_t index, const Token& token)
      : table_(table), index_(index), token_(token) {}

  template <typename Vector>
  ordered_json numbers(const char* key, const Vector& v) const {
    ordered_json out = ordered_json::array();
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i]))
        throw DatasetError(std::string(table_) + ".json: record " + std::to_string(index_) + " (token " +
                           quote_for_error(token_) + "): key '" + key + "': element " + std::to_string(i) +
                           " is not finite");
      out.push_back(v[i]);
    }
    return out;
  }

  ordered_json rotation(const char* key, const Eigen::Quaterniond& q) const {
    return numbers(key, Eigen::Vector4d(q.w(), q.x(), q.y(), q.z()));
  }

 private:
  const char* table_;
  std::size_t index_;
  const Token& token_;
};

ordered_json write(const RecordWriter&, const Attribute& a) {
  return {{"token", a.token}, {"name", a.name}, {"description", a.description}};
}

ordered_json write(const RecordWriter& w, const CalibratedSensor& c) {
  ordered_json out = {{"token", c.token},
                      {"sensor_token", c.sensor_token},
                      {"translation", w.numbers("translation", c.translation)},
                      {"rotation", w.rotation("rotation", c.rotation)}};
  ordered_json k = ordered_json::array();
  if (c.camera_intrinsic)
    for (int r = 0; r < 3; ++r)
      k.push_back(w.numbers("camera_intrinsic", Eigen::Vector3d(c.camera_intrinsic->row(r).transpose())));
  out["camera_intrinsic"] = k;
  return out;
}

ordered_json write(const RecordWriter&, const Category& c) {
  ordered_json out = {{"token", c.token}, {"name", c.name}, {"description", c.description}};
  if (c.index) out["index"] = *c.index;
  return out;
}

ordered_json write(const RecordWriter& w, const EgoPose& e) {
  return {{"token", e.token},
          {"timestamp", e.timestamp},
          {"rotation", w.rotation("rotation", e.rotation)},
          {"translation", w.numbers("translation", e.translation)}};
}

ordered_json write(const RecordWriter&, const Instance& i) {
  return {{"token", i.token},
          {"category_token", i.category_token},
          {"nbr_annotations", i.nbr_annotations},
          {"first_annotation_token", i.first_annotation_token},
          {"last_annotation_token", i.last_annotation_token}};
}

ordered_json write(const RecordWriter&, const Log& l) {
  return {{"token", l.token},
          {"logfile", l.logfile},
          {"vehicle", l.vehicle},
          {"date_captured", l.date_captured},
          {"location", l.location}};
}

ordered_json write(const RecordWriter&, const Map& m) {
  return {{"category", m.category}, {"token", m.token}, {"filename", m.filename}, {"log_tokens", m.log_tokens}};
}

ordered_json write(const RecordWriter&, const Sample& s) {
  return {{"token", s.token}, {"timestamp", s.timestamp}, {"prev", s.prev}, {"next", s.next},
          {"scene_token", s.scene_token}};
}

ordered_json write(const RecordWriter& w, const SampleAnnotation& a) {
  return {{"token", a.token},
          {"sample_token", a.sample_token},
          {"instance_token", a.instance_token},
          {"visibility_token", a.visibility_token},
          {"attribute_tokens", a.attribute_tokens},
          {"translation", w.numbers("translation", a.translation)},
          {"size", w.numbers("size", a.size)},
          {"rotation", w.rotation("rotation", a.rotation)},
          {"prev", a.prev},
          {"next", a.next},
          {"num_lidar_pts", a.num_lidar_pts},
          {"num_radar_pts", a.num_radar_pts}};
}

ordered_json write(const RecordWriter&, const SampleData& d) {
  return {{"token", d.token},
          {"sample_token", d.sample_token},
          {"ego_pose_token", d.ego_pose_token},
          {"calibrated_sensor_token", d.calibrated_sensor_token},
          {"timestamp", d.timestamp},
          {"fileformat", d.fileformat},
          {"is_key_frame", d.is_key_frame},
          {"height", d.height},
          {"width", d.width},
          {"filename", d.filename},
          {"prev", d.prev},
          {"next", d.next}};
}

ordered_json write(const RecordWriter&, const Scene& s) {
  return {{"token", s.token},
          {"log_token", s.log_token},
          {"nbr_samples", s.nbr_samples},
          {"first_sample_token", s.first_sample_token},
          {"last_sample_token", s.last_sample_token},
          {"name", s.name},
          {"description", s.description}};
}

ordered_json write(const RecordWriter&, const Sensor& s) {
  return {{"token", s.token}, {"channel", s.channel}, {"modality", s.modality}};
}

ordered_json write(const RecordWriter&, const Visibility& v) {
  return {{"description", v.description}, {"token", v.token}, {"level", v.level}};
}

bool same(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) { return a.coeffs() == b.coeffs(); }

}  // namespace

// ---- equality ----

bool operator==(const Attribute& a, const Attribute& b) {
  return std::tie(a.token, a.name, a.description) == std::tie(b.token, b.name, b.description);
}
bool operator==(const CalibratedSensor& a, const CalibratedSensor& b) {
  return a.token == b.token && a.sensor_token == b.sensor_token && a.translation == b.translation &&
         same(a.rotation, b.rotation) && a.camera_intrinsic.has_value() == b.camera_intrinsic.has_value() &&
         (!a.camera_intrinsic || *a.camera_intrinsic == *b.camera_intrinsic);
}
bool operator==(const Category& a, const Category& b) {
  return std::tie(a.token, a.name, a.description, a.index) == std::tie(b.token, b.name, b.description, b.index);
}
bool operator==(const EgoPose& a, const EgoPose& b) {
  return a.token == b.token && a.translation == b.translation && same(a.rotation, b.rotation) &&
         a.timestamp == b.timestamp;
}
bool operator==(const Instance& a, const Instance& b) {
  return std::tie(a.token, a.category_token, a.nbr_annotations, a.first_annotation_token, a.last_annotation_token) ==
         std::tie(b.token, b.category_token, b.nbr_annotations, b.first_annotation_token, b.last_annotation_token);
}
bool operator==(const Log& a, const Log& b) {
  return std::tie(a.token, a.logfile, a.vehicle, a.date_captured, a.location) ==
         std::tie(b.token, b.logfile, b.vehicle, b.date_captured, b.location);
}
bool operator==(const Map& a, const Map& b) {
  return std::tie(a.token, a.log_tokens, a.category, a.filename) == std::tie(b.token, b.log_tokens, b.category, b.filename);
}
bool operator==(const Sample& a, const Sample& b) {
  return std::tie(a.token, a.timestamp, a.scene_token, a.next, a.prev) ==
         std::tie(b.token, b.timestamp, b.scene_token, b.next, b.prev);
}
bool operator==(const SampleAnnotation& a, const SampleAnnotation& b) {
  return std::tie(a.token, a.sample_token, a.instance_token, a.attribute_tokens, a.visibility_token, a.num_lidar_pts,
                  a.num_radar_pts, a.next, a.prev) ==
             std::tie(b.token, b.sample_token, b.instance_token, b.attribute_tokens, b.visibility_token,
                      b.num_lidar_pts, b.num_radar_pts, b.next, b.prev) &&
         a.translation == b.translation && a.size == b.size && same(a.rotation, b.rotation);
}
bool operator==(const SampleData& a, const SampleData& b) {
  return std::tie(a.token, a.sample_token, a.ego_pose_token, a.calibrated_sensor_token, a.filename, a.fileformat,
                  a.width, a.height, a.timestamp, a.is_key_frame, a.next, a.prev) ==
         std::tie(b.token, b.sample_token, b.ego_pose_token, b.calibrated_sensor_token, b.filename, b.fileformat,
                  b.width, b.height, b.timestamp, b.is_key_frame, b.next, b.prev);
}
bool operator==(const Scene& a, const Scene& b) {
  return std::tie(a.token, a.name, a.description, a.log_token, a.nbr_samples, a.first_sample_token,
                  a.last_sample_token) == std::tie(b.token, b.name, b.description, b.log_token, b.nbr_samples,
                                                   b.first_sample_token, b.last_sample_token);
}
bool operator==(const Sensor& a, const Sensor& b) {
  return std::tie(a.token, a.channel, a.modality) == std::tie(b.token, b.channel, b.modality);
}
bool operator==(const Visibility& a, const Visibility& b) {
  return std::tie(a.token, a.level, a.description) == std::tie(b.token, b.level, b.description);
}

// ---- table names ----

template <> const char* table_name<Attribute>() { return "attribute"; }
template <> const char* table_name<CalibratedSensor>() { return "calibrated_sensor"; }
template <> const char* table_name<Category>() { return "category"; }
template <> const char* table_name<EgoPose>() { return "ego_pose"; }
template <> const char* table_name<Instance>() { return "instance"; }
template <> const char* table_name<Log>() { return "log"; }
template <> const char* table_name<Map>() { return "map"; }
template <> const char* table_name<Sample>() { return "sample"; }
template <> const char* table_name<SampleAnnotation>() { return "sample_annotation"; }
template <> const char* table_name<SampleData>() { return "sample_data"; }
template <> const char* table_name<Scene>() { return "scene"; }
template <> const char* table_name<Sensor>() { return "sensor"; }
template <> const char* table_name<Visibility>() { return "visibility"; }

// ---- parse / serialise ----

template <typename Record>
std::vector<Record> parse_table(std::string_view json_text, const std::string& source) {
  using Event = json::parse_event_t;
  std::vector<Record> records;
  const std::string kind = std::string(table_name<Record>()) + " records";
  // Each record is read and discarded as soon as its closing brace is parsed.
  auto on_event = [&](int depth, Event event, json& parsed) -> bool {
    const bool opens = event == Event::object_start || event == Event::array_start;
    if (depth == 0) {
      if (event == Event::object_start || event == Event::value)
        throw DatasetError(source + ": expected a JSON array of " + kind + ", got " +
                           (event == Event::object_start ? std::string("an object") : describe_json(parsed)));
      return true;
    }
    if (depth == 1) {
      if (event == Event::object_end) {
        Record record;
        read(JsonFields(parsed, record_where(parsed, source, records.size())), record);
        records.push_back(std::move(record));
        return false;
      }
      if (event == Event::array_start || event == Event::value)
        throw DatasetError(source + ": record " + std::to_string(records.size()) + ": expected an object, got " +
                           (event == Event::array_start ? std::string("an array") : describe_json(parsed)));
      return true;
    }
    if (opens && depth >= kMaxDepth)
      throw DatasetError(source + ": record " + std::to_string(records.size()) + ": values nested deeper than " +
                         std::to_string(kMaxDepth) + " levels");
    return true;
  };
  try {
    const json discarded = json::parse(json_text.data(), json_text.data() + json_text.size(), on_event);
    (void)discarded;
  } catch (const json::exception& e) {
    throw DatasetError(source + ": invalid JSON after " + std::to_string(records.size()) + " complete records: " +
                       e.what());
  }
  return records;
}

template <typename Record>
std::string serialise_table(const std::vector<Record>& records) {
  std::string out = "[";
  for (std::size_t i = 0; i < records.size(); ++i) {
    out += i == 0 ? "\n" : ",\n";
    try {
      out += write(RecordWriter(table_name<Record>(), i, records[i].token), records[i]).dump();
    } catch (const json::exception& e) {  // a string that is not UTF-8
      throw DatasetError(std::string(table_name<Record>()) + ".json: record " + std::to_string(i) + " (token " +
                         quote_for_error(records[i].token) + "): cannot be written as JSON: " + e.what());
    }
  }
  out += "\n]\n";
  return out;
}

template <typename Record>
std::vector<Record> read_table_file(const std::string& path) {
  return parse_table<Record>(read_file_bytes(path, kMaxTableBytes), path);
}

template <typename Record>
void write_table_file(const std::string& path, const std::vector<Record>& records) {
  write_file_bytes(path, serialise_table(records));
}

#define TODA_NUSCENES_TABLE(Record)                                                          \
  template std::vector<Record> parse_table<Record>(std::string_view, const std::string&);   \
  template std::string serialise_table<Record>(const std::vector<Record>&);                 \
  template std::vector<Record> read_table_file<Record>(const std::string&);                 \
  template void write_table_file<Record>(const std::string&, const std::vector<Record>&);

TODA_NUSCENES_TABLE(Attribute)
TODA_NUSCENES_TABLE(CalibratedSensor)
TODA_NUSCENES_TABLE(Category)
TODA_NUSCENES_TABLE(EgoPose)
TODA_NUSCENES_TABLE(Instance)
TODA_NUSCENES_TABLE(Log)
TODA_NUSCENES_TABLE(Map)
TODA_NUSCENES_TABLE(Sample)
TODA_NUSCENES_TABLE(SampleAnnotation)
TODA_NUSCENES_TABLE(SampleData)
TODA_NUSCENES_TABLE(Scene)
TODA_NUSCENES_TABLE(Sensor)
TODA_NUSCENES_TABLE(Visibility)
#undef TODA_NUSCENES_TABLE

}  // namespace toda::data::nuscenes
