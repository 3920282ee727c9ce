// The 13 JSON tables of a nuScenes v1.0 database (attribute, calibrated_sensor,
// category, ego_pose, instance, log, map, sample, sample_annotation,
// sample_data, scene, sensor, visibility), one struct per record, with field
// names and types exactly as the nuScenes schema defines them.
//
// parse_table<R>() turns the text of `<version>/<table>.json` (a JSON array of
// records) into records; serialise_table<R>() writes them back so that
// parse_table() returns equal records.
//
// Guarantees:
//  - parse_table() validates every record: a missing key, a value of the
//    wrong type (a string for a number, a float for an integer, an array of
//    the wrong length), a non-finite number, an empty "token", a negative
//    count or size, or a rotation that is not a unit quaternion throws
//    DatasetError naming `source` (the table's file), the record index, its
//    token when it has one, and the key. Malformed JSON throws DatasetError
//    with the parser's position. Nothing partial is ever returned.
//  - Keys the schema does not define are ignored (so newer tables still
//    load); category's optional "index" (nuScenes-lidarseg) is kept.
//  - Parsing streams: one record is materialised at a time, so the large
//    tables of v1.0-trainval do not need a full JSON document in memory.
//  - This file checks records one by one; references between tables are
//    checked by nuscenes_database.h.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace toda::data::nuscenes {

using Token = std::string;

struct Attribute {
  Token token;
  std::string name;
  std::string description;
};

struct CalibratedSensor {
  Token token;
  Token sensor_token;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();                // sensor origin in the ego frame
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();         // sensor -> ego; JSON order w, x, y, z
  std::optional<Eigen::Matrix3d> camera_intrinsic;                     // JSON [] for non-cameras
};

struct Category {
  Token token;
  std::string name;
  std::string description;
  std::optional<int> index;  // only in nuScenes-lidarseg's category.json
};

struct EgoPose {
  Token token;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();         // ego origin in the global frame
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // ego -> global
  std::int64_t timestamp = 0;                                    // microseconds
};

struct Instance {
  Token token;
  Token category_token;
  int nbr_annotations = 0;
  Token first_annotation_token;
  Token last_annotation_token;
};

struct Log {
  Token token;
  std::string logfile;
  std::string vehicle;
  std::string date_captured;  // YYYY-MM-DD
  std::string location;
};

struct Map {
  Token token;
  std::vector<Token> log_tokens;
  std::string category;  // "semantic_prior"
  std::string filename;  // relative to the dataset root, e.g. maps/<hash>.png
};

struct Sample {
  Token token;
  std::int64_t timestamp = 0;
  Token scene_token;
  Token next;  // "" at the end of the scene
  Token prev;  // "" at the start of the scene
};

struct SampleAnnotation {
  Token token;
  Token sample_token;
  Token instance_token;
  std::vector<Token> attribute_tokens;
  Token visibility_token;                                        // may be ""
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();         // box centre, global frame
  Eigen::Vector3d size = Eigen::Vector3d::Zero();                // width, length, height
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  // box -> global
  int num_lidar_pts = 0;
  int num_radar_pts = 0;
  Token next;
  Token prev;
};

struct SampleData {
  Token token;
  Token sample_token;
  Token ego_pose_token;
  Token calibrated_sensor_token;
  std::string filename;    // relative to the dataset root
  std::string fileformat;  // "pcd" for LiDAR and radar, "jpg" for cameras
  int width = 0;
  int height = 0;
  std::int64_t timestamp = 0;
  bool is_key_frame = false;
  Token next;
  Token prev;
};

struct Scene {
  Token token;
  std::string name;
  std::string description;
  Token log_token;
  int nbr_samples = 0;
  Token first_sample_token;
  Token last_sample_token;
};

struct Sensor {
  Token token;
  std::string channel;   // LIDAR_TOP, CAM_FRONT, RADAR_FRONT, ...
  std::string modality;  // camera, lidar or radar
};

struct Visibility {
  Token token;
  std::string level;  // v0-40, v40-60, v60-80, v80-100
  std::string description;
};

// Field-by-field equality (quaternions compare their four coefficients).
bool operator==(const Attribute& a, const Attribute& b);
bool operator==(const CalibratedSensor& a, const CalibratedSensor& b);
bool operator==(const Category& a, const Category& b);
bool operator==(const EgoPose& a, const EgoPose& b);
bool operator==(const Instance& a, const Instance& b);
bool operator==(const Log& a, const Log& b);
bool operator==(const Map& a, const Map& b);
bool operator==(const Sample& a, const Sample& b);
bool operator==(const SampleAnnotation& a, const SampleAnnotation& b);
bool operator==(const SampleData& a, const SampleData& b);
bool operator==(const Scene& a, const Scene& b);
bool operator==(const Sensor& a, const Sensor& b);
bool operator==(const Visibility& a, const Visibility& b);

// The table's name, which is also its file's stem: table_name<Sample>() is
// "sample" (file sample.json).
template <typename Record>
const char* table_name();

// Parses the text of one table file. `source` names the file in errors.
template <typename Record>
std::vector<Record> parse_table(std::string_view json_text, const std::string& source);

// The table as JSON text (an array of records, one per line, keys in schema
// order). Throws DatasetError, naming the record, for a value JSON cannot
// hold (a non-finite number).
template <typename Record>
std::string serialise_table(const std::vector<Record>& records);

// File helpers over the two above. read_table_file throws DatasetError when
// the file cannot be read or is larger than kMaxTableBytes (checked before
// reading: the largest table of v1.0-trainval, sample_data.json, is well
// under 1 GiB; parsing takes several times the file in memory).
inline constexpr std::size_t kMaxTableBytes = std::size_t{2} << 30;
template <typename Record>
std::vector<Record> read_table_file(const std::string& path);
template <typename Record>
void write_table_file(const std::string& path, const std::vector<Record>& records);

}  // namespace toda::data::nuscenes
