// toda: the command line. `toda demo` runs the embedded local cluster.
#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <exception>
#include <iostream>
#include <nlohmann/json.hpp>

#include "client/augment_command.h"
#include "client/build_info.h"
#include "client/certs_command.h"
#include "client/completion_command.h"
#include "client/control_commands.h"
#include "client/data_commands.h"
#include "client/eval_commands.h"
#include "client/local_cluster.h"
#include "client/sensor_command.h"
#include "client/synth_command.h"
#include "client/unknown_command.h"
#include "client/viz_command.h"
#include "client/curve_plot_command.h"
#include "client/with_model/detect_command.h"
#include "client/with_model/fraction_plot_command.h"
#include "client/with_model/run_command.h"
#include "client/with_model/train_command.h"
#include "server/process_metrics.h"

int main(int argc, char** argv) {
  // Logs go to stderr so that stdout carries only results (e.g. `data info --json`).
  spdlog::set_default_logger(spdlog::stderr_color_mt("toda"));
  {  // toda_build_info on every /metrics this process serves
    const toda::client::BuildInfo b = toda::client::build_info();
    toda::server::set_process_build_info(b.version, b.commit);
  }
  CLI::App app{"toda: Target-Oriented Domain Augmentation for LiDAR 3D detection"};
  app.require_subcommand(1);

  toda::client::LocalClusterOptions cluster;
  auto* demo = app.add_subcommand("demo", "Run the embedded local cluster on synthetic data");
  demo->add_option("--trainers", cluster.trainers, "Trainer processes (ranks)")->check(CLI::Range(1, 64));
  demo->add_option("--steps", cluster.steps, "Training steps")->check(CLI::Range(2, 1000000));
  demo->add_option("--backend", cluster.backend, "Collective backend")->check(CLI::IsMember({"gloo", "nccl"}));
  demo->add_option("--timeout", cluster.timeout_s, "Seconds before the run is abandoned")->check(CLI::PositiveNumber);
  demo->add_flag("--insecure", cluster.insecure, "Serve the data plane in plaintext (default: mTLS, fresh certificates)");

  toda::client::TrainerProcessOptions trainer;
  auto* trainer_cmd = app.add_subcommand("trainer", "Run one trainer rank (started by the local cluster)");
  trainer_cmd->group("");  // internal
  trainer_cmd->add_option("--rank", trainer.rank)->required();
  trainer_cmd->add_option("--world-size", trainer.world_size)->required();
  trainer_cmd->add_option("--store-host", trainer.store_host);
  trainer_cmd->add_option("--store-port", trainer.store_port)->required();
  trainer_cmd->add_option("--store-prefix", trainer.store_prefix)->required();
  trainer_cmd->add_option("--data", trainer.data_target)->required();
  trainer_cmd->add_option("--experiment", trainer.experiment_id)->required();
  trainer_cmd->add_option("--backend", trainer.backend)->check(CLI::IsMember({"gloo", "nccl"}));
  trainer_cmd->add_option("--steps", trainer.steps);
  toda::client::add_security_flags(trainer_cmd, trainer.security);

  int exit_code = 0;
  toda::client::add_data_commands(app, exit_code);
  toda::client::add_eval_commands(app, exit_code);
  toda::client::add_synth_command(app, exit_code);
  toda::client::add_sensor_commands(app, exit_code);
  toda::client::add_augment_command(app, exit_code);
  toda::client::add_viz_commands(app, exit_code);
  toda::client::add_control_commands(app, exit_code);
  toda::client::add_certs_commands(app, exit_code);
  toda::client::add_train_command(app, exit_code);
  toda::client::add_detect_command(app, exit_code);
  toda::client::add_run_command(app, exit_code);
  toda::client::add_plot_commands(app, exit_code);
  toda::client::add_fraction_plot_command(*app.get_subcommand("plot"), exit_code);
  toda::client::add_cluster_commands(app, exit_code);
  toda::client::add_completion_command(app, exit_code);

  bool version_json = false;
  auto* version = app.add_subcommand("version", "Print this binary's version, commit, build type, compiler and LibTorch");
  version->add_flag("--json", version_json, "Print JSON");

  if (const auto unknown = toda::client::check_command_name(app, argc, argv)) {
    std::cerr << *unknown << "\n";
    return static_cast<int>(CLI::ExitCodes::ExtrasError);
  }
  CLI11_PARSE(app, argc, argv);
  try {
    if (*version) {
      const toda::client::BuildInfo b = toda::client::build_info();
      if (version_json) {
        std::cout << nlohmann::ordered_json{{"version", b.version}, {"commit", b.commit},
                                            {"build_type", b.build_type}, {"compiler", b.compiler},
                                            {"torch", b.torch_version}, {"cuda", b.cuda}}
                         .dump()
                  << "\n";
      } else {
        std::cout << "toda " << b.version << " (commit " << b.commit << ", " << b.build_type << ", " << b.compiler
                  << ", LibTorch " << b.torch_version << ", CUDA " << b.cuda << ")\n";
      }
      return 0;
    }
    if (*demo) return toda::client::run_local_cluster(cluster);
    if (*trainer_cmd) return toda::client::run_trainer_process(trainer);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return exit_code;
}
