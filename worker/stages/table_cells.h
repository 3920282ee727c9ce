// The cells of the results tables (results_table.h, seed_summary.h) and
// their JSON numbers, in one place so that both tables print a value alike.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace toda::stages {

// `v` with `digits` decimals; "-" when not finite.
std::string fixed_cell(double v, int digits);

// A label fraction in percent: "1%", "100%", "0.1%" below one percent.
std::string labels_cell(double fraction);

// A closed gap in percent ("75.0%"); "-" when unset.
std::string gap_cell(const std::optional<double>& gap);

// A finite number, or null (NaN and infinities are not JSON).
nlohmann::ordered_json number_or_null(double v);
nlohmann::ordered_json optional_number(const std::optional<double>& v);

}  // namespace toda::stages
