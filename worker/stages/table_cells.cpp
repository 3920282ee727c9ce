#include "worker/stages/table_cells.h"

#include <cmath>
#include <cstdio>

namespace toda::stages {

std::string fixed_cell(double v, int digits) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string labels_cell(double fraction) {
  const double percent = fraction * 100.0;
  return fixed_cell(percent, percent < 1 ? 1 : 0) + "%";
}

std::string gap_cell(const std::optional<double>& gap) { return gap ? fixed_cell(*gap * 100, 1) + "%" : "-"; }

nlohmann::ordered_json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json optional_number(const std::optional<double>& v) {
  return v ? number_or_null(*v) : nlohmann::ordered_json(nullptr);
}

}  // namespace toda::stages
