// toda-coordinator: the coordinator alone, `toda coordinator`'s flags at the
// top level (client/coordinator_command.h). The coordinator holds no tensors,
// and this executable links no LibTorch (toda_client and toda_server only),
// so its process starts fast and stays small; `toda coordinator` runs the
// same code from the `toda` binary, which loads LibTorch for its other
// commands.
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>

#include "client/build_info.h"
#include "client/coordinator_command.h"
#include "server/process_metrics.h"

int main(int argc, char** argv) {
  spdlog::set_default_logger(spdlog::stderr_color_mt("toda"));
  const toda::client::BuildInfo b = toda::client::build_info();
  toda::server::set_process_build_info(b.version, b.commit);
  CLI::App app{"toda-coordinator: the toda coordinator (until Ctrl-C / SIGTERM)"};
  toda::client::CoordinatorCommandOptions options;
  toda::client::add_coordinator_options(&app, options);
  bool version = false;
  app.add_flag("--version", version, "Print the version and commit, then exit");
  CLI11_PARSE(app, argc, argv);
  if (version) {
    std::cout << "toda-coordinator " << b.version << " (commit " << b.commit << ")\n";
    return 0;
  }
  try {
    return toda::client::run_coordinator(options);
  } catch (const std::exception& e) {
    std::cerr << "toda-coordinator: " << e.what() << "\n";
    return 1;
  }
}
