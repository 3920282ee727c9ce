#include "client/sensor_evidence_plot.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "client/line_plot.h"

namespace toda::client {

namespace {

constexpr double kDeg = M_PI / 180.0;
const Rgb kFit{214, 39, 40};

// A vertical red line at x from y = lo to hi.
PlotSeries marker_line(double x, double lo, double hi) {
  PlotSeries s;
  s.x = {x, x};
  s.y = {lo, hi};
  s.color = kFit;
  return s;
}

// counts[i] covers [origin + i bin, origin + (i + 1) bin); merged `merge` at a time, kept in [lo, hi].
PlotSeries histogram(const std::vector<double>& counts, double origin, double bin, int merge, double lo, double hi,
                     double scale, const std::string& name) {
  PlotSeries s;
  s.name = name;
  for (std::size_t i = 0; i + static_cast<std::size_t>(merge) <= counts.size(); i += static_cast<std::size_t>(merge)) {
    const double x = (origin + (static_cast<double>(i) + merge / 2.0) * bin) * scale;
    if (x < lo || x > hi) continue;
    double c = 0;
    for (int k = 0; k < merge; ++k) c += counts[i + static_cast<std::size_t>(k)];
    s.x.push_back(x);
    s.y.push_back(c + 1);  // log axis: empty bins at 1
  }
  return s;
}

// Bins merged so that [lo, hi] (in `scale` units) holds at most about `points` points.
int merge_for(double lo, double hi, double bin, double scale, int points) {
  return std::max(1, static_cast<int>(std::ceil((hi - lo) / (bin * scale) / points)));
}

double peak(const PlotSeries& s) { return s.y.empty() ? 1.0 : *std::max_element(s.y.begin(), s.y.end()); }

}  // namespace

RgbImage render_sensor_evidence(const data::SensorInference& inference, int panel_width, int height) {
  const auto& ev = inference.evidence;
  if (inference.beams.empty() || ev.elevation_counts.empty() || ev.azimuth_step_counts.empty() || ev.comb.empty())
    throw std::invalid_argument("sensor evidence: the inference holds no evidence to draw");
  const data::SensorModel& m = inference.model;

  PlotPanel elevation;
  elevation.title = std::to_string(m.beams()) + " beams";
  elevation.x_label = "elevation from the sensor, deg";
  elevation.y_label = "returns + 1";
  elevation.log_y = true;
  const double lo = m.vfov_min() / kDeg - 1.0, hi = m.vfov_max() / kDeg + 1.0;
  PlotSeries h = histogram(ev.elevation_counts, ev.elevation_min, ev.elevation_bin,
                           merge_for(lo, hi, ev.elevation_bin, 1.0 / kDeg, panel_width / 2), lo, hi, 1.0 / kDeg, "returns");
  const double top = peak(h);
  elevation.series.push_back(std::move(h));
  for (double a : m.inclinations) elevation.series.push_back(marker_line(a / kDeg, 1.0, top));
  elevation.series.back().name = "fitted beams";

  PlotPanel steps;
  const double step = 360.0 / m.columns;
  steps.title = "azimuth steps within a beam";
  steps.x_label = "step, deg";
  steps.y_label = "pairs + 1";
  steps.log_y = true;
  PlotSeries s = histogram(ev.azimuth_step_counts, 0.0, ev.step_bin,
                           merge_for(0.0, 3.5 * step, ev.step_bin, 1.0 / kDeg, panel_width / 2), 0.0, 3.5 * step,
                           1.0 / kDeg, "steps");
  const double steps_top = peak(s);
  steps.series.push_back(std::move(s));
  steps.series.push_back(marker_line(step, 1.0, steps_top));
  steps.series.back().name = "360 / " + std::to_string(m.columns);

  PlotPanel comb;
  comb.title = "column comb";
  comb.x_label = "columns";
  comb.y_label = "mean resultant length";
  PlotSeries c;
  c.name = "alignment";
  for (const auto& [columns, r] : ev.comb) {
    c.x.push_back(columns);
    c.y.push_back(r);
  }
  comb.series.push_back(std::move(c));
  comb.series.push_back(marker_line(m.columns, 0.0, 1.0));
  comb.series.back().name = std::to_string(m.columns);
  comb.y_range = std::make_pair(0.0, 1.0);

  return render_panels({elevation, steps, comb}, panel_width, height);
}

}  // namespace toda::client
