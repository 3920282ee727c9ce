// The evidence picture of `toda sensor infer` (augment/data/sensor_inference.h):
// three line-chart panels (client/line_plot.h) side by side:
//   1. the elevation histogram of the returns seen from the inferred sensor
//      origin (the VFOV +- 1 deg, bins merged to about two pixels, log
//      counts), with a red vertical line at every inferred beam;
//   2. the histogram of azimuth steps between neighbouring returns of a beam
//      (up to 3.5 inferred steps, likewise), with a red line at
//      360 deg / columns;
//   3. the comb: mean resultant length against the column count over the
//      searched window, the chosen count marked.
// Guarantees: a pure function of the inference and the size; throws
// std::invalid_argument for an inference without evidence or beams.
#pragma once

#include "augment/data/sensor_inference.h"
#include "client/png_image.h"

namespace toda::client {

RgbImage render_sensor_evidence(const data::SensorInference& inference, int panel_width = 520, int height = 380);

}  // namespace toda::client
