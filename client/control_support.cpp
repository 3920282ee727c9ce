#include "client/control_support.h"

#include <google/protobuf/util/json_util.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>

#include "client/text_table.h"

namespace toda::client {

void add_common(CLI::App* cmd, ControlOptions& o) {
  cmd->add_option("--coordinator", o.coordinator, "Coordinator address host:port (env TODA_COORDINATOR)")
      ->capture_default_str();
  cmd->add_flag("--json", o.json, "Print JSON (proto3 JSON mapping) instead of text");
  cmd->add_option("--connect-timeout", o.connect_timeout_s, "Seconds to wait for the coordinator")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  add_security_flags(cmd, o.security);
}

std::unique_ptr<CoordinatorClient> connect(const ControlOptions& o) {
  apply_security_flags(o.security);
  CoordinatorClientOptions options;
  options.target = o.coordinator;
  options.connect_timeout = std::chrono::milliseconds(static_cast<std::int64_t>(o.connect_timeout_s * 1000));
  return std::make_unique<CoordinatorClient>(options);
}

std::string to_json(const google::protobuf::Message& m, bool pretty) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = pretty;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  std::string out;
  const auto status = google::protobuf::util::MessageToJsonString(m, &out, options);
  if (!status.ok()) throw std::runtime_error("JSON: " + status.ToString());
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string duration_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const auto s = static_cast<std::int64_t>(std::llround(seconds));
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof(buf), "%lldh%02lldm", static_cast<long long>(s / 3600),
                  static_cast<long long>((s % 3600) / 60));
  } else if (s >= 60) {
    std::snprintf(buf, sizeof(buf), "%lldm%02llds", static_cast<long long>(s / 60), static_cast<long long>(s % 60));
  } else {
    std::snprintf(buf, sizeof(buf), "%llds", static_cast<long long>(s));
  }
  return buf;
}

std::string age_text(std::int64_t unix_ms) {
  if (unix_ms <= 0) return "-";
  return duration_text(static_cast<double>(now_ms() - unix_ms) / 1000.0) + " ago";
}

std::string utc_text(std::int64_t unix_ms) {
  if (unix_ms <= 0) return "-";
  const std::time_t seconds = static_cast<std::time_t>(unix_ms / 1000);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%S", &tm);
  char millis[8];
  std::snprintf(millis, sizeof(millis), ".%03dZ", static_cast<int>(unix_ms % 1000));
  return std::string(buffer) + millis;
}

std::string time_text(std::int64_t unix_ms, bool utc) { return utc ? utc_text(unix_ms) : age_text(unix_ms); }

const char* attempt_text(v1::AttemptStatus s) {
  switch (s) {
    case v1::ATTEMPT_STATUS_PENDING: return "pending";
    case v1::ATTEMPT_STATUS_RUNNING: return "running";
    case v1::ATTEMPT_STATUS_SUCCEEDED: return "succeeded";
    case v1::ATTEMPT_STATUS_FAILED: return "failed";
    case v1::ATTEMPT_STATUS_CANCELLED: return "cancelled";
    default: return "-";
  }
}

std::string byte_text(std::int64_t bytes) {
  static const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double value = static_cast<double>(bytes);
  int unit = 0;
  while (value >= 1024 && unit < 4) {
    value /= 1024;
    ++unit;
  }
  char buffer[32];
  if (unit == 0) {
    std::snprintf(buffer, sizeof(buffer), "%lld B", static_cast<long long>(bytes));
  } else {
    std::snprintf(buffer, sizeof(buffer), "%.1f %s", value, units[unit]);
  }
  return buffer;
}

void print_table(const std::vector<std::vector<std::string>>& rows) { std::cout << aligned_columns(rows); }

}  // namespace toda::client
