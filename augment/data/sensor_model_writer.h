// The inverse of parse_sensor_model: a SensorModel as the text of a sensor
// YAML (configs/sensors/*.yaml), for sensors that were measured rather than
// taken from a datasheet (`toda sensor infer`).
//
// The text lists every beam (inclinations_deg, top beam first, 9 significant
// digits), points_per_channel, sweep_hz, the mount (x, y, z and roll, pitch,
// yaw in degrees, from the rotation's Z-Y-X angles, the order
// parse_sensor_model composes them in), range, noise, intensity and
// beam_divergence_mrad. `comment` (any number of lines) opens the file as
// '# ' lines.
//
// Guarantees: parse_sensor_model_text(sensor_model_yaml(m)) gives back m's
// beams, columns, ranges and probabilities to 1e-9 relative and its mount
// to 1e-9 m / rad (tests/data/sensor_inference_test.cpp round-trips every
// configs/sensors/*.yaml). A model parse_sensor_model would refuse (no
// beams, columns < 1, ...) throws toda::data::DatasetError naming the
// model; write_sensor_model writes atomically (file_io.h) and names the path
// on failure.
#pragma once

#include <string>

#include "augment/data/sensor_model.h"

namespace toda::data {

std::string sensor_model_yaml(const SensorModel& model, const std::string& comment = "");
void write_sensor_model(const std::string& path, const SensorModel& model, const std::string& comment = "");

}  // namespace toda::data
