// Command-line parsing shared by the C++ benchmarks: CLI11, with --help
// printing the options and exiting 0, and a parse error becoming the
// std::invalid_argument every benchmark's main reports (exit status 2).
#pragma once

#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace toda::bench {

// --model (the detector YAML) and --benchmark (the synthetic benchmark whose
// scans are measured), which every detector benchmark takes.
inline void add_scan_options(CLI::App& app, std::string& model, std::string& benchmark) {
  app.add_option("--model", model, "detector config");
  app.add_option("--benchmark", benchmark, "synthetic benchmark config (the scans)");
}

inline void parse_bench_args(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::fputs(app.help().c_str(), stdout);
    std::exit(0);
  } catch (const CLI::ParseError& e) {
    throw std::invalid_argument(e.what());
  }
}

}  // namespace toda::bench
