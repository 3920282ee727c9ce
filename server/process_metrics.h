// The metrics every toda process exports besides its own (coordinator,
// trainer, augmenter): the standard process collector's series, read from
// /proc/self at each scrape (prometheus-cpp has no process collector), and
// the build the process runs.
//
//   process_cpu_seconds_total       counter: user + system CPU time
//   process_resident_memory_bytes   gauge: resident set size
//   process_virtual_memory_bytes    gauge: virtual memory size
//   process_open_fds                gauge: open file descriptors
//   process_max_fds                 gauge: the soft limit on them
//   process_start_time_seconds      gauge: start time, seconds since the Unix epoch
//   toda_build_info{version,commit} gauge: always 1
//
// A series whose /proc file cannot be read (not Linux) is left out rather
// than reported as 0. Thread-safe.
#pragma once

#include <prometheus/metric_family.h>
#include <prometheus/registry.h>

#include <string>
#include <vector>

namespace toda::server {

// Names the build in toda_build_info; "unknown" until called (the `toda`
// binary calls it first thing with client/build_info.h's values).
void set_process_build_info(const std::string& version, const std::string& commit);

// The process and build families, as of now.
std::vector<prometheus::MetricFamily> process_metric_families();

// `registry`'s samples and the process families, in the text format
// (0.0.4): what every /metrics endpoint serves.
std::string exposition_text(prometheus::Registry& registry);

}  // namespace toda::server
