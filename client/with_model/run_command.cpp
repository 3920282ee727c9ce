#include "client/with_model/run_command.h"

#include <spdlog/spdlog.h>

#include <exception>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <yaml-cpp/yaml.h>
#include <cstdio>
#include <string>
#include <vector>

#include "worker/stages/experiment_config.h"
#include "worker/stages/experiment_runner.h"
#include "worker/stages/results_table.h"
#include "worker/stages/seed_summary.h"

namespace toda::client {
namespace {

struct RunCommandOptions {
  std::vector<std::string> configs;
  std::vector<std::string> overrides;
  std::vector<std::string> tables;
  std::string device;
  std::string out;
  std::string source_only;
  std::string oracle;
  std::string plan;
  std::string size;
  bool fresh = false;
  bool json = false;
};

std::string percent_tag(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", fraction * 100.0);
  std::string s = buf;
  for (char& c : s)
    if (c == '.') c = 'p';
  return s + "pct";
}

// Prints a benchmark's runs for one size as lines a shell script reads:
//   frames <domain> <split> <count>
//   run <name> <config> <teacher or -> <override>...
int print_plan(const std::string& path, const std::string& size) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
  const std::string dir = std::filesystem::absolute(path).parent_path().string();
  const YAML::Node sizes = root["sizes"];
  if (!sizes || !sizes[size]) throw std::invalid_argument(path + ": no size '" + size + "' under sizes");
  const YAML::Node chosen = sizes[size];
  try {
    for (const auto& domain : chosen["frames"])
      for (const auto& split : domain.second)
        std::cout << "frames " << domain.first.as<std::string>() << " " << split.first.as<std::string>() << " "
                  << split.second.as<long long>() << "\n";
    std::vector<std::string> common;
    for (const auto& s : chosen["set"]) common.push_back(s.as<std::string>());
    const std::string experiments = (std::filesystem::path(dir) / "../experiments").lexically_normal().string();
    for (const auto& run : root["runs"]) {
      const std::string config = run["config"].as<std::string>();
      const std::string stem = std::filesystem::path(config).stem().string();
      const std::string teacher = run["teacher"] ? run["teacher"].as<std::string>() : "-";
      std::vector<std::pair<std::string, std::vector<std::string>>> expanded;
      if (run["fractions"]) {
        for (const auto& f : run["fractions"]) {
          const double fraction = f.as<double>();
          expanded.push_back({stem + "_" + percent_tag(fraction), {"labels.fraction=" + f.as<std::string>()}});
        }
      } else {
        expanded.push_back({stem, {}});
      }
      for (auto& [name, sets] : expanded) {
        std::cout << "run " << name << " " << experiments << "/" << config << " " << teacher << " name=" << name;
        for (const auto& s : common) std::cout << " " << s;
        for (const auto& s : sets) std::cout << " " << s;
        std::cout << "\n";
      }
    }
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(path + ": malformed benchmark runs: " + e.what());
  }
  return 0;
}

const stages::ResultRow* find_row(const std::vector<stages::ResultRow>& rows, const std::string& name) {
  for (const auto& r : rows)
    if (r.name == name) return &r;
  return nullptr;
}

void fill_gaps(std::vector<stages::ResultRow>& rows, const RunCommandOptions& o) {
  if (o.source_only.empty() || o.oracle.empty()) return;
  const stages::ResultRow* so = find_row(rows, o.source_only);
  const stages::ResultRow* oracle = find_row(rows, o.oracle);
  if (!so || !oracle) {
    spdlog::warn("run: closed gap needs rows named '{}' and '{}'", o.source_only, o.oracle);
    return;
  }
  const stages::ResultRow so_copy = *so, oracle_copy = *oracle;
  for (auto& r : rows) stages::set_closed_gaps(r, so_copy, oracle_copy);
}

void print(const std::vector<stages::ResultRow>& rows, bool json) {
  if (json) {
    nlohmann::ordered_json out = nlohmann::ordered_json::array();
    for (const auto& r : rows) out.push_back(stages::to_json(r));
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << stages::format_results_table(rows);
  }
}

// Several results of one run (one per training seed): the mean and spread
// per run instead of one line per result.
void print_seed_summary(const std::vector<stages::ResultRow>& rows, const RunCommandOptions& o) {
  std::vector<stages::SeedSummaryRow> summary = stages::summarise_seeds(rows);
  if (!o.source_only.empty() && !o.oracle.empty() &&
      !stages::set_closed_gaps_of_means(summary, o.source_only, o.oracle)) {
    spdlog::warn("run: closed gap needs rows named '{}' and '{}'", o.source_only, o.oracle);
  }
  if (o.json) {
    nlohmann::ordered_json out = nlohmann::ordered_json::array();
    for (const auto& r : summary) out.push_back(stages::to_json(r));
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << stages::format_seed_summary_table(summary);
  }
}

int run(const RunCommandOptions& o) {
  std::vector<stages::ResultRow> rows;
  if (!o.plan.empty()) return print_plan(o.plan, o.size.empty() ? "small" : o.size);
  if (!o.tables.empty()) {
    if (!o.configs.empty()) throw std::invalid_argument("run: give configs or --table files, not both");
    for (const auto& path : o.tables) rows.push_back(stages::load_result_row(path));
    if (stages::has_repeated_runs(rows)) {
      print_seed_summary(rows, o);
      return 0;
    }
    fill_gaps(rows, o);
    print(rows, o.json);
    return 0;
  }
  if (o.configs.empty()) throw std::invalid_argument("run: no experiment config given");
  // Load every config first, so that a typo in the last one fails before
  // hours of training in the first.
  std::vector<stages::ExperimentConfig> configs;
  for (const auto& path : o.configs) {
    std::vector<std::string> overrides = o.overrides;
    if (!o.device.empty()) overrides.push_back("device=" + o.device);
    if (!o.out.empty()) {
      // As an override, so that paths derived from output_dir (the default
      // label split file) follow it.
      std::string out = std::filesystem::absolute(o.out).lexically_normal().string();
      if (o.configs.size() > 1) out += "/" + std::filesystem::path(path).stem().string();
      overrides.push_back("output_dir=" + out);
    }
    configs.push_back(stages::load_experiment_config(path, overrides));
  }
  for (auto& c : configs) {
    if (o.fresh && std::filesystem::exists(c.output_dir)) {
      // Only the stage markers: checkpoints are then resumed from nothing
      // because the trainer is told not to resume.
      for (auto stage : {stages::ExperimentStage::kTargetMix, stages::ExperimentStage::kPseudoLabel,
                         stages::ExperimentStage::kAdvMix, stages::ExperimentStage::kEvaluate}) {
        std::error_code ec;
        std::filesystem::remove(stages::stage_dir(c, stage) + "/done.json", ec);
      }
    }
    stages::StageRuntime runtime;
    runtime.resume = !o.fresh;
    spdlog::info("run: experiment {} ({}) -> {}", c.name, c.source, c.output_dir);
    rows.push_back(stages::run_experiment(c, runtime));
    const auto& r = rows.back();
    spdlog::info("run: {}: AP {:.4f}, NDS {:.4f}, KITTI AP_3D R40 {:.4f} ({:.0f} s)", r.name, r.ap, r.nds, r.kitti_ap,
                 r.total_seconds);
  }
  fill_gaps(rows, o);
  print(rows, o.json);
  return 0;
}

}  // namespace

void add_run_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<RunCommandOptions>();
  auto* cmd = app.add_subcommand("run", "Run TODA experiments (stage 1, pseudo-labels, stage 2, evaluation)");
  cmd->add_option("configs", o->configs, "Experiment configs, e.g. configs/experiments/toda.yaml");
  cmd->add_option("--set", o->overrides, "Override a config key: dotted.key=value (repeatable)");
  cmd->add_option("--table", o->tables,
                  "Only print the table of these results.json files (several seeds of a run: their mean and "
                  "spread)");
  cmd->add_option("--device", o->device, "cpu, cuda or cuda:N (instead of the config's device)");
  cmd->add_option("--out", o->out, "Output folder instead of the config's output_dir");
  cmd->add_option("--source-only", o->source_only, "Name of the source-only row, for the closed gap");
  cmd->add_option("--oracle", o->oracle, "Name of the oracle row, for the closed gap");
  cmd->add_option("--plan", o->plan, "Print the runs of a benchmark runs file (bench/run_benchmark.sh)")
      ->group("");
  cmd->add_option("--size", o->size, "The benchmark size for --plan (small, medium, full)")->group("");
  cmd->add_flag("--fresh", o->fresh, "Run every stage again instead of resuming");
  cmd->add_flag("--json", o->json, "Print the results as JSON");
  cmd->callback([o, &exit_code] {
    try {
      exit_code = run(*o);
    } catch (const std::exception& e) {
      spdlog::error("run: {}", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace toda::client
