#include "augment/data/kitti_dataset.h"

#include <spdlog/spdlog.h>

#include <filesystem>

#include "augment/data/geometry.h"
#include "augment/data/file_io.h"
#include "augment/data/kitti_split.h"
#include "augment/data/kitti_text.h"
#include "augment/data/kitti_velodyne.h"

namespace toda::data {

namespace {

std::string data_folder_for(const std::string& split, const std::string& configured) {
  if (!configured.empty()) return configured;
  return split == "test" ? "testing" : "training";
}

void require_valid_split_name(const std::string& root, const std::string& split) {
  if (!is_valid_kitti_frame_id(split))
    throw DatasetError(root + ": split name " + kitti::quote_token(split) + " is not a file name ([A-Za-z0-9_-]+)");
}

bool is_directory(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_directory(path, ec);
}

std::string file_of(const std::string& data_dir, const char* folder, const std::string& id, const char* ext) {
  return data_dir + "/" + folder + "/" + id + ext;
}

}  // namespace

// ---------------------------------------------------------------------------
// KittiReader

KittiReader::KittiReader(std::string root, std::string split, KittiReaderOptions options)
    : root_(std::move(root)), split_(std::move(split)), options_(std::move(options)) {
  require_valid_split_name(root_, split_);
  split_path_ = root_ + "/ImageSets/" + split_ + ".txt";
  data_dir_ = root_ + "/" + data_folder_for(split_, options_.data_folder);
  ids_ = read_kitti_split(split_path_);
  id_set_.insert(ids_.begin(), ids_.end());
  if (!is_directory(data_dir_ + "/velodyne"))
    throw DatasetError(data_dir_ + "/velodyne: not a directory (split " + split_path_ + ")");
  has_labels_ = is_directory(data_dir_ + "/label_2");
  spdlog::debug("kitti: {} frames in {} ({})", ids_.size(), split_path_, has_labels_ ? "labelled" : "no labels");
}

void KittiReader::require_in_split(const std::string& frame_id) const {
  if (id_set_.count(frame_id) == 0)
    throw DatasetError(split_path_ + ": frame " + kitti::quote_token(frame_id) + " is not in this split");
}

KittiCalib KittiReader::read_calib(const std::string& frame_id) const {
  require_in_split(frame_id);
  return read_kitti_calib(file_of(data_dir_, "calib", frame_id, ".txt"));
}

std::vector<KittiObject> KittiReader::read_objects(const std::string& frame_id) const {
  require_in_split(frame_id);
  if (!has_labels_) return {};
  return read_kitti_labels(file_of(data_dir_, "label_2", frame_id, ".txt"));
}

Frame KittiReader::read(const std::string& frame_id) const {
  require_in_split(frame_id);
  Frame frame;
  frame.dataset = DatasetKind::kKitti;
  frame.frame_id = frame_id;
  frame.sensor = options_.sensor;
  frame.points = read_kitti_velodyne(file_of(data_dir_, "velodyne", frame_id, ".bin"));
  if (has_labels_) {
    const std::string label_path = file_of(data_dir_, "label_2", frame_id, ".txt");
    const std::vector<KittiObject> objects = read_kitti_labels(label_path);
    bool any = false;
    for (const KittiObject& o : objects) any = any || !o.is_dont_care();
    if (any) {
      const KittiCalib calib = read_calib(frame_id);
      for (const KittiObject& o : objects) {
        if (o.is_dont_care()) continue;
        Box3D box = kitti_object_to_box(o, calib);
        if (!box.center.allFinite() || !box.size.allFinite() || !std::isfinite(box.heading))
          throw DatasetError(kitti::where(label_path, o.line) + ": the object converts to a non-finite LiDAR box");
        frame.boxes.push_back(std::move(box));
      }
    }
  }
  shift_z(frame, ground_shift_z(DatasetKind::kKitti));
  if (options_.count_points && !frame.boxes.empty()) {
    const std::vector<int> counts = count_points_in_boxes(frame.points.xyzi, frame.boxes);
    for (std::size_t i = 0; i < counts.size(); ++i) frame.boxes[i].num_points = counts[i];
  }
  return frame;
}

// ---------------------------------------------------------------------------
// KittiWriter

KittiWriter::KittiWriter(std::string root, std::string split, KittiWriterOptions options)
    : root_(std::move(root)), split_(std::move(split)), options_(std::move(options)) {
  require_valid_split_name(root_, split_);
  data_dir_ = root_ + "/" + data_folder_for(split_, options_.data_folder);
  make_directories(root_ + "/ImageSets");
  for (const char* folder : {"velodyne", "label_2", "calib"}) make_directories(data_dir_ + "/" + folder);
}

KittiWriter::~KittiWriter() {
  if (!finished_ && !ids_.empty())
    spdlog::warn("kitti: writer for {} split '{}' destroyed before finish(): ImageSets/{}.txt not written",
                 root_, split_, split_);
}

void KittiWriter::write(const Frame& frame) { write(frame, options_.default_calib); }

void KittiWriter::write(const Frame& frame, const KittiCalib& calib) {
  const std::string& id = frame.frame_id;
  if (finished_) throw DatasetError(root_ + ": write of frame " + kitti::quote_token(id) + " after finish()");
  if (!is_valid_kitti_frame_id(id))
    throw DatasetError(root_ + ": frame id " + kitti::quote_token(id) + " is not a KITTI frame id ([A-Za-z0-9_-]+)");
  if (id_set_.count(id) != 0) throw DatasetError(root_ + ": frame " + kitti::quote_token(id) + " written twice");
  try {
    frame.points.check_consistent(id);
  } catch (const std::invalid_argument& e) {
    throw DatasetError(root_ + ": frame " + id + ": " + e.what());
  }
  const std::string velodyne_path = file_of(data_dir_, "velodyne", id, ".bin");
  const std::string label_path = file_of(data_dir_, "label_2", id, ".txt");
  const std::string calib_path = file_of(data_dir_, "calib", id, ".txt");
  const double shift = ground_shift_z(DatasetKind::kKitti);

  // Convert and check everything first, so that a bad frame writes nothing.
  // Boxes are converted with the calibration as it will be read back (the
  // text keeps 13 significant digits), and one the reader would reject (a
  // singular or non-finite one) is rejected here.
  const std::string calib_text = format_kitti_calib(calib);
  const KittiCalib written_calib = parse_kitti_calib(calib_text, calib_path);
  PointMatrix points = frame.points.xyzi;
  points.col(2).array() -= static_cast<float>(shift);
  const std::string scan = encode_kitti_velodyne(points, velodyne_path);
  std::vector<KittiObject> objects;
  objects.reserve(frame.boxes.size());
  for (std::size_t i = 0; i < frame.boxes.size(); ++i) {
    const std::string where = label_path + ": box " + std::to_string(i);
    Box3D box = frame.boxes[i];
    check_box_for_kitti(box, where);
    box.center.z() -= shift;
    objects.push_back(box_to_kitti_object(box, written_calib, options_.image));
    check_object_for_kitti(objects.back(), where);
  }

  write_file_atomically(calib_path, calib_text);
  write_file_atomically(label_path, format_kitti_labels(objects));
  write_file_atomically(velodyne_path, scan);
  ids_.push_back(id);
  id_set_.insert(id);
}

void KittiWriter::finish() {
  write_file_atomically(root_ + "/ImageSets/" + split_ + ".txt", format_kitti_split(ids_));
  finished_ = true;
  spdlog::debug("kitti: wrote {} frames of split '{}' under {}", ids_.size(), split_, root_);
}

std::unique_ptr<DatasetReader> open_kitti_reader(const std::string& root, const std::string& split) {
  return std::make_unique<KittiReader>(root, split);
}

std::unique_ptr<DatasetWriter> open_kitti_writer(const std::string& root, const std::string& split) {
  return std::make_unique<KittiWriter>(root, split);
}

}  // namespace toda::data
