// ProgressDisplay: a training run's progress on stderr. On a terminal, one
// bar redrawn in place:
//   [train] epoch 3/20 [=======>      ] 120/400  loss 1.234 (heatmap 0.981
//   loc 0.253)  lr 1.2e-03  5.3 samples/s  ETA 02:13
// otherwise (logs, CI) the same text as plain lines every `every_steps`
// steps and at the last step.
#pragma once

#include <cstdio>

#include "worker/stages/detector_trainer.h"

namespace toda::stages {

class ProgressDisplay {
 public:
  ProgressDisplay(ProgressStyle style, int every_steps, std::FILE* out = stderr);
  ~ProgressDisplay();  // ends a bar's line
  ProgressDisplay(const ProgressDisplay&) = delete;
  ProgressDisplay& operator=(const ProgressDisplay&) = delete;

  void update(const StepProgress& progress);
  // Ends the bar's line (once); later updates start a new one.
  void finish();

 private:
  ProgressStyle style_;
  int every_;
  std::FILE* out_;
  bool open_line_ = false;
};

// The text of one progress line (without a newline).
std::string format_progress(const StepProgress& progress, int bar_width);

// "mm:ss", or "h:mm:ss" past an hour; "--:--" for a negative or non-finite time.
std::string format_duration(double seconds);

}  // namespace toda::stages
