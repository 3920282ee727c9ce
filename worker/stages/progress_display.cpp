#include "worker/stages/progress_display.h"

#include <unistd.h>

#include <cmath>
#include <string>

namespace toda::stages {

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long s = std::lround(seconds);
  char buffer[32];
  if (s >= 3600)
    std::snprintf(buffer, sizeof buffer, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  else
    std::snprintf(buffer, sizeof buffer, "%02ld:%02ld", s / 60, s % 60);
  return buffer;
}

std::string format_progress(const StepProgress& p, int bar_width) {
  std::string line = "[" + p.stage + "] epoch " + std::to_string(p.epoch + 1) + "/" + std::to_string(p.epochs) + " ";
  if (bar_width > 0) {
    const double frac = p.total_steps > 0 ? static_cast<double>(p.step) / static_cast<double>(p.total_steps) : 0.0;
    const int filled = static_cast<int>(std::floor(frac * bar_width));
    line += "[";
    for (int i = 0; i < bar_width; ++i) line += i < filled ? '=' : (i == filled ? '>' : ' ');
    line += "] ";
  }
  char buffer[256];
  std::snprintf(buffer, sizeof buffer, "%lld/%lld  loss %.4f", static_cast<long long>(p.step),
                static_cast<long long>(p.total_steps), p.loss.total);
  line += buffer;
  if (!p.loss.parts.empty()) {
    line += " (";
    for (std::size_t i = 0; i < p.loss.parts.size(); ++i) {
      std::snprintf(buffer, sizeof buffer, "%s%s %.4f", i ? " " : "", p.loss.parts[i].name.c_str(),
                    p.loss.parts[i].value);
      line += buffer;
    }
    line += ")";
  }
  std::snprintf(buffer, sizeof buffer, "  lr %.2e  %.1f samples/s  ETA %s", p.loss.learning_rate,
                p.samples_per_second, format_duration(p.eta_seconds).c_str());
  line += buffer;
  return line;
}

ProgressDisplay::ProgressDisplay(ProgressStyle style, int every_steps, std::FILE* out)
    : style_(style), every_(every_steps < 1 ? 1 : every_steps), out_(out) {
  if (style_ == ProgressStyle::kAuto) style_ = isatty(fileno(out_)) ? ProgressStyle::kBar : ProgressStyle::kLines;
}

ProgressDisplay::~ProgressDisplay() { finish(); }

void ProgressDisplay::update(const StepProgress& p) {
  if (style_ == ProgressStyle::kNone) return;
  if (style_ == ProgressStyle::kBar) {
    std::fprintf(out_, "\r%s\033[K", format_progress(p, 24).c_str());
    std::fflush(out_);
    open_line_ = true;
    if (p.step >= p.total_steps) finish();
    return;
  }
  if (p.step % every_ == 0 || p.step >= p.total_steps || p.step == 1) {
    std::fprintf(out_, "%s\n", format_progress(p, 0).c_str());
    std::fflush(out_);
  }
}

void ProgressDisplay::finish() {
  if (!open_line_) return;
  std::fputc('\n', out_);
  std::fflush(out_);
  open_line_ = false;
}

}  // namespace toda::stages
