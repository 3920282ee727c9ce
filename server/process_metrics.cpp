#include "server/process_metrics.h"

#include <prometheus/text_serializer.h>
#include <sys/resource.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>

namespace toda::server {

namespace {

struct BuildLabels {
  std::mutex mu;
  std::string version = "unknown";
  std::string commit = "unknown";
};

BuildLabels& build_labels() {
  static BuildLabels labels;
  return labels;
}

prometheus::MetricFamily single(const std::string& name, const std::string& help, prometheus::MetricType type,
                                double value) {
  prometheus::MetricFamily f;
  f.name = name;
  f.help = help;
  f.type = type;
  prometheus::ClientMetric m;
  if (type == prometheus::MetricType::Counter) {
    m.counter.value = value;
  } else {
    m.gauge.value = value;
  }
  f.metric.push_back(m);
  return f;
}

// The fields of /proc/self/stat after the command name (which may hold
// spaces and parentheses): field 3 of proc(5) is fields[0].
std::optional<std::vector<std::string>> stat_fields() {
  std::ifstream in("/proc/self/stat");
  std::string text;
  if (!std::getline(in, text)) return std::nullopt;
  const auto close = text.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream rest(text.substr(close + 1));
  std::vector<std::string> fields;
  for (std::string f; rest >> f;) fields.push_back(f);
  if (fields.size() < 22) return std::nullopt;
  return fields;
}

std::optional<double> boot_time_seconds() {
  std::ifstream in("/proc/stat");
  for (std::string key; in >> key;) {
    if (key == "btime") {
      double value = 0;
      if (in >> value) return value;
      return std::nullopt;
    }
    in.ignore(1 << 20, '\n');
  }
  return std::nullopt;
}

}  // namespace

void set_process_build_info(const std::string& version, const std::string& commit) {
  auto& b = build_labels();
  std::lock_guard<std::mutex> lock(b.mu);
  b.version = version;
  b.commit = commit;
}

std::vector<prometheus::MetricFamily> process_metric_families() {
  using prometheus::MetricType;
  std::vector<prometheus::MetricFamily> out;
  const double ticks = static_cast<double>(::sysconf(_SC_CLK_TCK));
  const double page = static_cast<double>(::sysconf(_SC_PAGESIZE));
  if (const auto f = stat_fields(); f && ticks > 0) {
    // proc(5): utime (14), stime (15), starttime (22), vsize (23), rss (24).
    const double cpu = (std::stod((*f)[11]) + std::stod((*f)[12])) / ticks;
    out.push_back(single("process_cpu_seconds_total", "Total user and system CPU time spent in seconds.",
                         MetricType::Counter, cpu));
    out.push_back(single("process_virtual_memory_bytes", "Virtual memory size in bytes.", MetricType::Gauge,
                         std::stod((*f)[20])));
    out.push_back(single("process_resident_memory_bytes", "Resident memory size in bytes.", MetricType::Gauge,
                         std::stod((*f)[21]) * page));
    if (const auto boot = boot_time_seconds()) {
      out.push_back(single("process_start_time_seconds", "Start time of the process since unix epoch in seconds.",
                           MetricType::Gauge, *boot + std::stod((*f)[19]) / ticks));
    }
  }
  std::error_code ec;
  double fds = 0;
  for (std::filesystem::directory_iterator it("/proc/self/fd", ec), end; !ec && it != end; it.increment(ec)) ++fds;
  if (!ec) out.push_back(single("process_open_fds", "Number of open file descriptors.", MetricType::Gauge, fds));
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) == 0) {
    out.push_back(single("process_max_fds", "Maximum number of open file descriptors.", MetricType::Gauge,
                         static_cast<double>(limit.rlim_cur)));
  }
  auto info = single("toda_build_info", "The toda build this process runs (always 1)", MetricType::Gauge, 1);
  {
    auto& b = build_labels();
    std::lock_guard<std::mutex> lock(b.mu);
    info.metric.front().label = {{"commit", b.commit}, {"version", b.version}};
  }
  out.push_back(std::move(info));
  return out;
}

std::string exposition_text(prometheus::Registry& registry) {
  auto families = registry.Collect();
  for (auto& f : process_metric_families()) families.push_back(std::move(f));
  std::ostringstream out;
  prometheus::TextSerializer().Serialize(out, families);
  return out.str();
}

}  // namespace toda::server
