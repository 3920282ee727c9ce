// build_scene: procedural street scenes, deterministic in the random stream.
//
// Layout (scene frame, road along +x, right-hand traffic, the ego in a
// right-side lane heading +x): on each side of the centre line come the
// driving lanes, an optional bike lane, an optional parking lane, the curb,
// the sidewalk (a furniture strip of trees, poles and signs next to the curb,
// then a walking strip with two lanes of pedestrians), the setback with
// bushes, and the buildings. Everything stands on the ground model (slope +
// roughness + curbs) and spans the sensors' range plus the distance anything
// moves during the sequence.
//
// Guarantees, which make per-box point counts exact after noise:
//   - every labelled object is a set of primitives inside its label box
//     shrunk by margin = 0.01 + 2 sigma (sigma: the sensors' largest range
//     noise);
//   - label boxes lie in disjoint strips or are spaced along their strip, at
//     least min_gap + 3 sigma from each other and from static primitives;
//     objects sharing a strip share one velocity, so this holds for the whole
//     sequence;
//   - each label box's bottom is clearance = 0.01 + 3 sigma * max|sin(beam
//     inclination)| above the ground's upper bound over its footprint, and
//     the box moves with the ground plane's slope;
//   - tree crowns and signs start above every label box's top.
//
// What the scene depends on: the scene config, the materials, the random
// stream, the sequence's duration and a ScanEnvelope, which summarises the
// sensors that will scan it (their largest range noise, steepest beam and
// farthest range). The sensor's mount, beam table and columns play no part
// beyond that, so one scene built for the envelope of several sensors can be
// scanned by each of them with exact point counts. build_scene(..., sensor,
// ...) is build_scene(..., scan_envelope(sensor), ...).
#pragma once

#include <vector>

#include "augment/data/sensor_model.h"
#include "augment/data/synth/materials.h"
#include "augment/data/synth/random.h"
#include "augment/data/synth/scene.h"
#include "augment/data/synth/scene_config.h"

namespace toda::data::synth {

// The sensor properties a scene's layout depends on. For several sensors,
// the worst case of each: the scene then keeps the guarantees above for
// every one of them.
struct ScanEnvelope {
  double range_noise_sigma = 0;    // metres
  double max_sin_inclination = 0;  // max |sin(beam inclination)|
  double max_range = 0;            // metres
};
ScanEnvelope scan_envelope(const SensorModel& sensor);
// Throws std::invalid_argument for an empty list.
ScanEnvelope scan_envelope(const std::vector<SensorModel>& sensors);

// `duration_s`: how long the sequence lasts (the scene must hold everything
// the sensors can see during it).
Scene build_scene(const SceneConfig& config, const MaterialTable& materials, const ScanEnvelope& envelope,
                  double duration_s, SampleRng& rng);
Scene build_scene(const SceneConfig& config, const MaterialTable& materials, const SensorModel& sensor,
                  double duration_s, SampleRng& rng);

// The margins above, for an envelope or a single sensor.
double label_margin(const ScanEnvelope& envelope);
double label_clearance(const ScanEnvelope& envelope);
double object_gap(const SceneConfig& config, const ScanEnvelope& envelope);
double label_margin(const SensorModel& sensor);
double label_clearance(const SensorModel& sensor);
double object_gap(const SceneConfig& config, const SensorModel& sensor);

}  // namespace toda::data::synth
