#include "augment/data/nuscenes_results.h"

#include <nlohmann/json.hpp>

#include <cmath>

#include "augment/data/dataset.h"
#include "augment/data/nuscenes_categories.h"
#include "augment/data/nuscenes_file_io.h"
#include "augment/data/nuscenes_json_fields.h"

namespace toda::data::nuscenes {

namespace {

using json = nlohmann::json;
using ordered_json = nlohmann::ordered_json;

// A detection is an object at depth 3 ({ "results": { token: [ {...} ] } });
// its arrays open at depth 4.
constexpr int kMaxDepth = 5;
constexpr const char* kMetaKeys[] = {"use_camera", "use_lidar", "use_radar", "use_map", "use_external"};

std::string box_where(const std::string& source, const std::string& sample_token, std::size_t index) {
  return source + ": results[" + quote_for_error(sample_token) + "][" + std::to_string(index) + "]";
}

// The checks that do not depend on JSON types; shared by reading and writing.
void check_detection(const Detection& d, const std::string& sample_key, const std::string& where) {
  const auto fail = [&](const char* key, const std::string& problem) {
    throw DatasetError(where + ": key '" + key + "': " + problem);
  };
  if (d.sample_token != sample_key)
    fail("sample_token", quote_for_error(d.sample_token) + " differs from the sample token it is listed under");
  if (!is_detection_name(d.detection_name))
    fail("detection_name", "unknown detection name " + quote_for_error(d.detection_name));
  if (!d.attribute_name.empty() && !is_detection_attribute(d.attribute_name))
    fail("attribute_name", "unknown attribute name " + quote_for_error(d.attribute_name));
  if (!std::isfinite(d.detection_score)) fail("detection_score", "not finite");
  if (!d.box.translation.allFinite()) fail("translation", "not finite");
  if (!d.box.size.allFinite() || (d.box.size.array() < 0).any()) fail("size", "not finite and non-negative");
  if (!d.velocity.allFinite()) fail("velocity", "not finite");
  if (d.ego_translation && !d.ego_translation->allFinite()) fail("ego_translation", "not finite");
  if (d.num_pts && *d.num_pts < -1) fail("num_pts", "must be -1 (unknown) or a non-negative count");
  const double norm = d.box.rotation.coeffs().norm();
  if (!(std::abs(norm - 1.0) <= JsonFields::kUnitQuaternionTolerance))
    fail("rotation", "not a unit quaternion (norm " + std::to_string(norm) + ")");
}

Detection read_detection(const json& object, const std::string& sample_key, const std::string& where) {
  const JsonFields f(object, where);
  Detection d;
  d.sample_token = f.token("sample_token");
  d.box.translation = f.vector3("translation");
  d.box.size = f.size3("size");
  d.box.rotation = f.rotation("rotation");
  d.velocity = f.vector2("velocity");
  d.detection_name = f.string("detection_name");
  d.detection_score = f.number("detection_score");
  d.attribute_name = f.string("attribute_name");
  if (f.has("ego_translation")) d.ego_translation = f.vector3("ego_translation");
  if (f.has("num_pts")) d.num_pts = f.integer("num_pts");
  check_detection(d, sample_key, where);
  return d;
}

ResultsMeta read_meta(const json& object, const std::string& source) {
  const JsonFields f(object, source + ": meta");
  ResultsMeta m;
  m.use_camera = f.boolean("use_camera");
  m.use_lidar = f.boolean("use_lidar");
  m.use_radar = f.boolean("use_radar");
  m.use_map = f.boolean("use_map");
  m.use_external = f.boolean("use_external");
  return m;
}

ordered_json numbers(std::initializer_list<double> values) {
  ordered_json out = ordered_json::array();
  for (double v : values) out.push_back(v);
  return out;
}

std::string serialise_checked(const Results& results) {
  ordered_json meta = ordered_json::object();
  const bool flags[] = {results.meta.use_camera, results.meta.use_lidar, results.meta.use_radar,
                        results.meta.use_map, results.meta.use_external};
  for (std::size_t i = 0; i < 5; ++i) meta[kMetaKeys[i]] = flags[i];
  std::string out = "{\"meta\": " + meta.dump() + ",\n\"results\": {";
  bool first_sample = true;
  for (const auto& [token, boxes] : results.detections) {
    out += first_sample ? "\n" : ",\n";
    first_sample = false;
    out += json(token).dump() + ": [";
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      const Detection& d = boxes[i];
      check_detection(d, token, box_where("results", token, i));
      const Eigen::Quaterniond& q = d.box.rotation;
      ordered_json box = {
          {"sample_token", d.sample_token},
          {"translation", numbers({d.box.translation.x(), d.box.translation.y(), d.box.translation.z()})},
          {"size", numbers({d.box.size.x(), d.box.size.y(), d.box.size.z()})},
          {"rotation", numbers({q.w(), q.x(), q.y(), q.z()})},
          {"velocity", numbers({d.velocity.x(), d.velocity.y()})}};
      if (d.ego_translation)
        box["ego_translation"] = numbers({d.ego_translation->x(), d.ego_translation->y(), d.ego_translation->z()});
      if (d.num_pts) box["num_pts"] = *d.num_pts;
      box["detection_name"] = d.detection_name;
      box["detection_score"] = d.detection_score;
      box["attribute_name"] = d.attribute_name;
      out += (i == 0 ? "\n" : ",\n") + box.dump();
    }
    out += "]";
  }
  out += "\n}}\n";
  return out;
}

}  // namespace

bool operator==(const ResultsMeta& a, const ResultsMeta& b) {
  return a.use_camera == b.use_camera && a.use_lidar == b.use_lidar && a.use_radar == b.use_radar &&
         a.use_map == b.use_map && a.use_external == b.use_external;
}

bool operator==(const Detection& a, const Detection& b) {
  return a.sample_token == b.sample_token && a.box.translation == b.box.translation && a.box.size == b.box.size &&
         a.box.rotation.coeffs() == b.box.rotation.coeffs() && a.velocity == b.velocity &&
         a.detection_name == b.detection_name && a.detection_score == b.detection_score &&
         a.attribute_name == b.attribute_name && a.ego_translation == b.ego_translation && a.num_pts == b.num_pts;
}

bool operator==(const Results& a, const Results& b) { return a.meta == b.meta && a.detections == b.detections; }

Results parse_results(std::string_view json_text, const std::string& source) {
  using Event = json::parse_event_t;
  Results out;
  bool saw_meta = false, saw_results = false;
  std::string top_key;               // the key being parsed at depth 1
  std::vector<Detection>* boxes = nullptr;  // the list of the sample being parsed
  std::string sample_key;
  const auto type_error = [&](const std::string& what, const std::string& expected, const std::string& got) {
    throw DatasetError(source + ": " + what + ": expected " + expected + ", got " + got);
  };
  auto on_event = [&](int depth, Event event, json& parsed) -> bool {
    const bool opens = event == Event::object_start || event == Event::array_start;
    if (opens && depth >= kMaxDepth)
      throw DatasetError(source + ": values nested deeper than " + std::to_string(kMaxDepth) + " levels");
    if (depth == 0) {
      if (event == Event::array_start || event == Event::value)
        type_error("top level", "an object with keys 'meta' and 'results'",
                   event == Event::array_start ? "an array" : describe_json(parsed));
      return true;
    }
    const bool known = top_key == "meta" || top_key == "results";
    if (depth == 1) {
      switch (event) {
        case Event::key:
          top_key = parsed.get<std::string>();
          if ((top_key == "meta" && saw_meta) || (top_key == "results" && saw_results))
            throw DatasetError(source + ": key '" + top_key + "' appears twice");
          return true;
        case Event::object_start: return true;
        case Event::object_end:
          if (top_key == "meta") { out.meta = read_meta(parsed, source); saw_meta = true; }
          if (top_key == "results") saw_results = true;
          return false;
        case Event::array_start:
        case Event::value:
          if (known)
            type_error("key '" + top_key + "'", "an object",
                       event == Event::array_start ? "an array" : describe_json(parsed));
          return false;
        case Event::array_end: return false;
      }
      return true;
    }
    if (top_key != "results") return true;  // inside meta or an unknown key
    if (depth == 2) {
      switch (event) {
        case Event::key: {
          sample_key = parsed.get<std::string>();
          const auto [it, inserted] = out.detections.emplace(sample_key, std::vector<Detection>{});
          if (!inserted) throw DatasetError(source + ": results: sample token " + quote_for_error(sample_key) +
                                            " appears twice");
          boxes = &it->second;
          return true;
        }
        case Event::array_start: return true;
        case Event::array_end: return false;
        case Event::object_start:
        case Event::value:
          type_error("results[" + quote_for_error(sample_key) + "]", "an array of boxes",
                     event == Event::object_start ? "an object" : describe_json(parsed));
          return false;
        case Event::object_end: return false;
      }
      return true;
    }
    if (depth == 3) {
      const std::string where = box_where(source, sample_key, boxes->size());
      switch (event) {
        case Event::object_end:
          boxes->push_back(read_detection(parsed, sample_key, where));
          return false;
        case Event::array_start:
        case Event::value:
          throw DatasetError(where + ": expected an object, got " +
                             (event == Event::array_start ? std::string("an array") : describe_json(parsed)));
        default: return true;
      }
    }
    return true;
  };
  try {
    const json discarded = json::parse(json_text.data(), json_text.data() + json_text.size(), on_event);
    (void)discarded;
  } catch (const json::exception& e) {
    throw DatasetError(source + ": invalid JSON: " + e.what());
  }
  if (!saw_meta) throw DatasetError(source + ": key 'meta': missing");
  if (!saw_results) throw DatasetError(source + ": key 'results': missing");
  return out;
}

std::string serialise_results(const Results& results) {
  try {
    return serialise_checked(results);
  } catch (const json::exception& e) {  // a string that is not UTF-8
    throw DatasetError(std::string("results: cannot be written as JSON: ") + e.what());
  }
}


Results read_results_file(const std::string& path) {
  return parse_results(read_file_bytes(path, kMaxResultsBytes), path);
}

void write_results_file(const std::string& path, const Results& results) {
  write_file_bytes(path, serialise_results(results));
}

std::vector<Detection> detections_from_boxes(const Token& sample_token, const std::vector<Box3D>& boxes,
                                             const Eigen::Isometry3d& lidar_to_global) {
  std::vector<Detection> out;
  out.reserve(boxes.size());
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const Box3D& b = boxes[i];
    const auto name = detection_name_for_box(b);
    if (!name)
      throw DatasetError("sample " + quote_for_error(sample_token) + ": box " + std::to_string(i) + " (class " +
                         to_string(b.cls) + ", label " + quote_for_error(b.label) + ") has no nuScenes detection name");
    Detection d;
    d.sample_token = sample_token;
    d.box = unified_to_global(b, lidar_to_global);
    if (b.velocity) d.velocity = velocity_unified_to_global(*b.velocity, lidar_to_global).head<2>();
    d.detection_name = *name;
    d.detection_score = b.score;
    d.attribute_name = default_attribute(*name, b.velocity ? b.velocity->norm() : 0.0);
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<Box3D> boxes_from_detections(const std::vector<Detection>& detections,
                                         const Eigen::Isometry3d& lidar_to_global) {
  std::vector<Box3D> out;
  out.reserve(detections.size());
  for (const Detection& d : detections) {
    Box3D b = global_to_unified(d.box, lidar_to_global);
    b.cls = class_of_detection_name(d.detection_name);
    b.label = d.detection_name;
    b.score = static_cast<float>(d.detection_score);
    b.velocity = velocity_global_to_unified(Eigen::Vector3d(d.velocity.x(), d.velocity.y(), 0.0), lidar_to_global);
    out.push_back(std::move(b));
  }
  return out;
}

}  // namespace toda::data::nuscenes
