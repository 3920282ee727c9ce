// `toda plot curve --log train.jsonl --out curve.png`: the training curves
// of a run's JSONL log (worker/stages/training_log.h) as a PNG of two
// panels: the loss and its parts against the global step (log scale), and
// the val AP of every evaluated class against the epoch (nuScenes-style
// mean car AP over 0.5 / 1 / 2 / 4 m, and KITTI AP_BEV R40).
//
//   toda plot curve --log runs/x/train.jsonl --out docs/images/learning_curve.png
//                   [--width 1200] [--height 420] [--title TEXT]
//
// Torch-free (client/line_plot.h, client/png_image.h). A log line that is
// not a JSON object of the layout above throws toda::data::DatasetError
// naming the file and line; a log without a step line is an error too.
#pragma once

#include <CLI/CLI.hpp>

#include <map>
#include <string>
#include <vector>

#include "client/line_plot.h"

namespace toda::client {

struct TrainingCurves {
  std::vector<double> steps;                                  // step lines, in file order
  std::map<std::string, std::vector<double>> loss;            // "total", parts: one value per step (NaN if absent)
  std::vector<double> eval_epochs;                            // eval lines
  std::map<std::string, std::vector<double>> eval_metrics;    // "car AP", "car AP_BEV R40", ... per eval line
};

TrainingCurves read_training_curves(const std::string& jsonl_path);

// The two panels of the picture.
std::vector<PlotPanel> curve_panels(const TrainingCurves& curves, const std::string& title);

void add_plot_commands(CLI::App& app, int& exit_code);

}  // namespace toda::client
