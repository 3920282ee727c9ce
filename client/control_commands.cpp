#include "client/control_commands.h"

#include <google/protobuf/util/json_util.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include "client/control_support.h"
#include "client/coordinator_command.h"
#include "client/coordinator_client.h"
#include "client/security_flags.h"
#include "client/stage_profile_table.h"
#include "client/text_table.h"
#include "client/toolbox_commands.h"
#include "server/coordinator_server.h"
#include "server/experiment_state.h"

namespace toda::client {

namespace {

const char* role_text(v1::WorkerRole r) {
  return r == v1::WORKER_ROLE_TRAINER ? "trainer" : r == v1::WORKER_ROLE_AUGMENTER ? "augmenter" : "?";
}

const char* worker_state_text(v1::WorkerState s) {
  switch (s) {
    case v1::WORKER_STATE_IDLE: return "idle";
    case v1::WORKER_STATE_BUSY: return "busy";
    case v1::WORKER_STATE_LOST: return "lost";
    default: return "?";
  }
}

// "step 120/1000 [####......] 12%" or "step 120" when the total is unknown.
std::string step_text(const v1::StageProgress& p, bool bar) {
  std::string out = "step " + std::to_string(p.step());
  if (p.total_steps() > 0) {
    const double f = std::min(1.0, static_cast<double>(p.step()) / static_cast<double>(p.total_steps()));
    out += "/" + std::to_string(p.total_steps());
    if (bar) {
      const int filled = static_cast<int>(std::lround(f * 20));
      out += " [" + std::string(static_cast<std::size_t>(filled), '#') +
             std::string(static_cast<std::size_t>(20 - filled), '.') + "]";
    }
    out += " " + std::to_string(static_cast<int>(std::floor(f * 100))) + "%";
  }
  return out;
}

std::string progress_line(const v1::StageProgress& p, bool bar) {
  std::string out = std::string(server::stage_name(p.stage())) + " g" + std::to_string(p.generation());
  if (p.total_epochs() > 0) {
    out += "  epoch " + std::to_string(p.epoch() + 1) + "/" + std::to_string(p.total_epochs());
  }
  out += "  " + step_text(p, bar);
  out += "  loss " + fixed_digits(p.loss(), 4);
  out += "  " + fixed_digits(p.samples_per_second(), 1) + " samples/s";
  out += "  ETA " + (p.eta_seconds() >= 0 ? duration_text(p.eta_seconds()) : std::string("?"));
  return out;
}

std::string plan_text(const v1::Experiment& e) {
  std::string out;
  for (const auto& p : e.plan()) {
    if (!out.empty()) out += " -> ";
    out += std::string(server::stage_name(p.stage())) + "(" + std::to_string(p.trainers()) + "T/" +
           std::to_string(p.augmenters()) + "A" + (p.gpus_per_trainer() ? "/" + std::to_string(p.gpus_per_trainer()) + "GPU" : "") +
           ")";
  }
  return out;
}

// "targetmix g1 failed (from step 40): worker w-3 ... lost", one line per attempt.
std::string attempt_line(const v1::AttemptSummary& a) {
  const std::string status = attempt_text(a.status());
  std::string out = std::string(server::stage_name(a.stage())) + " g" + std::to_string(a.generation()) + " " + status;
  if (a.start_step() > 0) out += " (from step " + std::to_string(a.start_step()) + ")";
  std::string error = a.error();
  if (error.rfind(status, 0) == 0) error.erase(0, status.size());  // "cancelled: why" after "cancelled"
  if (error.rfind(": ", 0) == 0) error.erase(0, 2);
  if (!error.empty()) out += ": " + error;
  return out;
}

// ------------------------------------------------------------ commands

struct SubmitOptions {
  ControlOptions common;
  std::string config_path;
  std::vector<std::string> overrides;
  std::string name;
  std::string idempotency_key;
  bool watch = false;
};

int run_watch(CoordinatorClient& client, const std::string& id, bool json);

int run_submit(const SubmitOptions& o) {
  std::ifstream in(o.config_path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read config '" + o.config_path + "'");
  std::stringstream text;
  text << in.rdbuf();
  v1::SubmitExperimentRequest request;
  request.set_config_yaml(text.str());
  request.set_config_path(o.config_path);
  for (const auto& s : o.overrides) request.add_overrides(s);
  request.set_name(o.name);
  request.set_idempotency_key(o.idempotency_key);
  auto client = connect(o.common);
  const auto response = client->submit(request);
  const auto& e = response.experiment();
  if (o.common.json) {
    std::cout << to_json(response) << "\n";
  } else {
    std::cout << e.id() << "  " << e.name() << "  " << server::state_name(e.state())
              << (response.created() ? "" : "  (already submitted with this idempotency key)") << "\n";
  }
  if (o.watch) return run_watch(*client, e.id(), o.common.json);
  return 0;
}

struct ListOptions {
  ControlOptions common;
  std::vector<std::string> states;
  int limit = 50;
  bool utc = false;
  bool watch = false;       // refresh every interval_s
  double interval_s = 2.0;
  double timeout_s = 0;     // --watch stops after this many seconds (0: at Ctrl-C)
};

// One table of the experiments (or their JSON).
void print_list(CoordinatorClient& client, const ListOptions& o, v1::ListExperimentsRequest request) {
  std::vector<v1::Experiment> experiments;
  while (static_cast<int>(experiments.size()) < o.limit) {
    const auto page = client.list(request);
    for (const auto& e : page.experiments()) {
      if (static_cast<int>(experiments.size()) < o.limit) experiments.push_back(e);
    }
    if (page.next_page_token().empty()) break;
    request.set_page_token(page.next_page_token());
  }
  if (o.common.json) {
    v1::ListExperimentsResponse all;
    for (const auto& e : experiments) *all.add_experiments() = e;
    std::cout << to_json(all, !o.watch) << std::endl;
    return;
  }
  std::vector<std::vector<std::string>> rows = {
      {"ID", "NAME", "OWNER", "STATE", "STAGE", "ATTEMPT", "PROGRESS", "UPDATED"}};
  for (const auto& e : experiments) {
    const bool done = server::is_final(e.state());
    rows.push_back({e.id(), e.name(), e.owner().empty() ? "-" : e.owner(), server::state_name(e.state()),
                    server::stage_name(e.current_stage()),
                    "g" + std::to_string(e.generation()) + " " + attempt_text(e.attempt_status()),
                    e.has_progress() && !done ? step_text(e.progress(), false) : "-",
                    time_text(e.updated_unix_ms(), o.utc)});
  }
  print_table(rows);
  std::cout.flush();
}

int run_list(const ListOptions& o) {
  v1::ListExperimentsRequest request;
  for (const auto& s : o.states) {
    const auto state = server::parse_state(s);
    if (!state) throw std::invalid_argument("--state '" + s + "' is not a state (QUEUED, TARGETMIX, ..., CANCELLED)");
    request.add_states(*state);
  }
  request.set_page_size(std::min(o.limit, 500));
  auto client = connect(o.common);
  if (!o.watch) {
    print_list(*client, o, request);
    return 0;
  }
  // --watch: the table again every interval, until --timeout (or Ctrl-C).
  // A terminal gets it redrawn in place; a pipe one table after another
  // (JSON: one line each).
  const bool tty = !o.common.json && ::isatty(STDOUT_FILENO);
  const auto start = std::chrono::steady_clock::now();
  const auto interval = std::chrono::milliseconds(static_cast<std::int64_t>(o.interval_s * 1000));
  for (bool first = true;; first = false) {
    if (tty) {
      std::cout << "\033[H\033[2J";
    } else if (!first && !o.common.json) {
      std::cout << "\n";
    }
    print_list(*client, o, request);
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (o.timeout_s > 0 && elapsed + o.interval_s > o.timeout_s) return 0;
    std::this_thread::sleep_for(interval);
  }
}

struct IdOptions {
  ControlOptions common;
  std::string id;
  std::string reason;
  bool profile = false;  // results: the stage profiles instead of the table
  bool utc = false;      // absolute UTC times instead of ages
};

void print_status(const v1::Experiment& e, bool utc) {
  std::cout << e.id() << "  " << e.name() << "\n";
  std::cout << "  state      " << server::state_name(e.state()) << "  (stage " << server::stage_name(e.current_stage())
            << ", attempt g" << e.generation() << " " << attempt_text(e.attempt_status()) << ")\n";
  std::cout << "  owner      " << (e.owner().empty() ? "-" : e.owner()) << "\n";
  std::cout << "  plan       " << plan_text(e) << "\n";
  if (e.has_progress()) std::cout << "  progress   " << progress_line(e.progress(), true) << "\n";
  if (!e.waiting_reason().empty()) std::cout << "  waiting    " << e.waiting_reason() << "\n";
  if (!e.error().empty()) std::cout << "  error      " << e.error() << "\n";
  for (int i = 0; i < e.attempts_size(); ++i) {
    std::cout << (i == 0 ? "  attempts   " : "             ") << attempt_line(e.attempts(i)) << "\n";
  }
  if (e.overrides_size() > 0) {
    std::string all;
    for (const auto& s : e.overrides()) all += (all.empty() ? "" : ", ") + s;
    std::cout << "  overrides  " << all << "\n";
  }
  std::cout << "  created    " << time_text(e.created_unix_ms(), utc) << ", updated "
            << time_text(e.updated_unix_ms(), utc) << "\n";
}

int run_status(const IdOptions& o) {
  auto client = connect(o.common);
  const auto e = client->get(o.id);
  if (o.common.json) {
    std::cout << to_json(e) << "\n";
    return 0;
  }
  print_status(e, o.utc);
  return 0;
}

// status, then what a bug report or a rerun needs: every attempt's times in
// UTC, the idempotency key, and the effective config (the submitted YAML
// with the overrides applied), as the workers received it.
int run_describe(const IdOptions& o) {
  auto client = connect(o.common);
  const auto e = client->get(o.id);
  if (o.common.json) {
    std::cout << to_json(e) << "\n";
    return 0;
  }
  print_status(e, /*utc=*/true);
  if (!e.idempotency_key().empty()) std::cout << "  idempotency key  " << e.idempotency_key() << "\n";
  if (e.attempts_size() > 0) {
    std::vector<std::vector<std::string>> rows = {{"  ATTEMPT", "STATUS", "FROM STEP", "CREATED", "STARTED", "ENDED"}};
    for (const auto& a : e.attempts()) {
      rows.push_back({"  " + std::string(server::stage_name(a.stage())) + " g" + std::to_string(a.generation()),
                      attempt_text(a.status()), std::to_string(a.start_step()), utc_text(a.created_unix_ms()),
                      utc_text(a.started_unix_ms()), utc_text(a.ended_unix_ms())});
    }
    print_table(rows);
  }
  std::cout << "config (as the workers receive it: the submitted YAML with the overrides applied):\n";
  std::istringstream lines(e.config_yaml());
  std::string line;
  while (std::getline(lines, line)) std::cout << "  " << line << "\n";
  return 0;
}

int run_watch(CoordinatorClient& client, const std::string& id, bool json) {
  const bool tty = !json && ::isatty(STDOUT_FILENO);
  v1::ExperimentState last = v1::EXPERIMENT_STATE_UNSPECIFIED;
  bool line_open = false;
  auto end_line = [&] {
    if (line_open) std::cout << "\n";
    line_open = false;
  };
  client.watch(id, [&](const v1::ExperimentEvent& ev) {
    if (json) {
      std::cout << to_json(ev, false) << std::endl;
    } else if (ev.has_snapshot()) {
      const auto& e = ev.snapshot();
      std::cout << e.id() << "  " << e.name() << "  " << server::state_name(e.state()) << "  (stage "
                << server::stage_name(e.current_stage()) << ", g" << e.generation() << " "
                << attempt_text(e.attempt_status()) << ")" << std::endl;
      // Every attempt that ended badly so far, then why the current one waits.
      for (const auto& a : e.attempts()) {
        if (a.status() == v1::ATTEMPT_STATUS_FAILED || a.status() == v1::ATTEMPT_STATUS_CANCELLED) {
          std::cout << "   " << attempt_line(a) << std::endl;
        }
      }
      if (!e.error().empty() && server::is_final(e.state())) std::cout << "   error: " << e.error() << std::endl;
      if (!e.waiting_reason().empty()) std::cout << "   " << e.waiting_reason() << std::endl;
      if (e.has_progress() && !server::is_final(e.state())) {
        std::cout << progress_line(e.progress(), true) << std::endl;
      }
    } else if (ev.has_state_change()) {
      end_line();
      std::cout << "-> " << server::state_name(ev.state_change().to_state()) << "  (" << ev.state_change().reason()
                << ")" << std::endl;
    } else if (ev.has_attempt()) {
      const auto& a = ev.attempt();
      if (a.status() == v1::ATTEMPT_STATUS_FAILED) {
        end_line();
        std::cout << "   " << server::stage_name(a.stage()) << " g" << a.generation() << " failed: " << a.reason()
                  << std::endl;
      } else if (a.status() == v1::ATTEMPT_STATUS_RUNNING) {
        end_line();
        std::cout << "   " << server::stage_name(a.stage()) << " g" << a.generation() << " running on "
                  << a.workers_size() << " worker(s)" << std::endl;
      }
    } else if (ev.has_progress()) {
      if (tty) {
        std::cout << "\r" << progress_line(ev.progress(), true) << "\033[K" << std::flush;
        line_open = true;
      } else {
        std::cout << progress_line(ev.progress(), false) << std::endl;
      }
    }
    if (ev.has_snapshot()) last = ev.snapshot().state();
    if (ev.has_state_change()) last = ev.state_change().to_state();
  });
  end_line();
  return last == v1::EXPERIMENT_STATE_SUCCEEDED ? 0 : 1;
}

int run_cancel(const IdOptions& o) {
  auto client = connect(o.common);
  const auto e = client->cancel(o.id, o.reason);
  if (o.common.json) {
    std::cout << to_json(e) << "\n";
  } else {
    std::cout << e.id() << "  " << server::state_name(e.state()) << "\n";
  }
  return 0;
}

int run_resume(const IdOptions& o) {
  auto client = connect(o.common);
  const auto e = client->resume(o.id, o.reason);
  if (o.common.json) {
    std::cout << to_json(e) << "\n";
  } else {
    std::cout << e.id() << "  " << server::state_name(e.state()) << "  (stage " << server::stage_name(e.current_stage())
              << ", attempt g" << e.generation() << " " << attempt_text(e.attempt_status()) << ")\n";
  }
  return 0;
}

int run_results(const IdOptions& o) {
  if (o.profile && std::filesystem::exists(o.id)) {  // a `toda run` output, no coordinator needed
    const std::vector<v1::StageProfile> profiles = profiles_from_results_file(o.id);
    if (o.common.json) {
      v1::GetResultsResponse r;
      for (const auto& p : profiles) *r.add_profiles() = p;
      std::cout << to_json(r) << "\n";
    } else {
      std::cout << format_stage_profiles(profiles);
    }
    return 0;
  }
  auto client = connect(o.common);
  const auto r = client->results(o.id);
  if (o.profile && !o.common.json) {
    std::cout << r.id() << "  " << server::state_name(r.state()) << "\n";
    std::cout << format_stage_profiles({r.profiles().begin(), r.profiles().end()});
    return 0;
  }
  if (o.common.json) {
    std::cout << to_json(r) << "\n";
    return 0;
  }
  std::cout << r.id() << "  " << server::state_name(r.state()) << "\n";
  if (r.rows_size() == 0) {
    std::cout << "no results yet\n";
    return 0;
  }
  // Like the paper's tables: AP and NDS in percent, closed gap in percent.
  std::vector<std::vector<std::string>> rows = {{"RUN", "SPLIT", "CLASS", "AP", "NDS", "CLOSED GAP"}};
  for (const auto& row : r.rows()) {
    rows.push_back({row.run(), row.split().empty() ? "-" : row.split(),
                    row.object_class().empty() ? "-" : row.object_class(), fixed_digits(100 * row.ap(), 1),
                    row.has_nds() ? fixed_digits(100 * row.nds(), 1) : "-",
                    row.has_closed_gap() ? fixed_digits(100 * row.closed_gap(), 1) + "%" : "-"});
  }
  print_table(rows);
  return 0;
}

struct WorkersOptions {
  ControlOptions common;
  bool all = false;
};

int run_workers(const WorkersOptions& o) {
  auto client = connect(o.common);
  const auto r = client->workers(o.all);
  if (o.common.json) {
    std::cout << to_json(r) << "\n";
    return 0;
  }
  std::vector<std::vector<std::string>> rows = {
      {"ID", "ROLE", "HOST", "STATE", "GEN", "GPUS", "CPUS", "ASSIGNMENT", "HEARTBEAT"}};
  for (const auto& w : r.workers()) {
    rows.push_back({w.worker_id(), role_text(w.role()), w.host(), worker_state_text(w.state()),
                    std::to_string(w.generation()), std::to_string(w.resources().gpus()),
                    std::to_string(w.resources().cpus()), w.assignment_id().empty() ? "-" : w.assignment_id(),
                    age_text(w.last_heartbeat_unix_ms())});
  }
  print_table(rows);
  return 0;
}

}  // namespace

void add_control_commands(CLI::App& app, int& exit_code) {
  add_coordinator_command(app, exit_code);
  {
    auto o = std::make_shared<SubmitOptions>();
    auto* cmd = app.add_subcommand("submit", "Submit an experiment config to the coordinator");
    cmd->add_option("config", o->config_path, "Experiment YAML (configs/experiments/*.yaml)")->required();
    cmd->add_option("--set", o->overrides, "Override a config key: dotted.key=value (repeatable)");
    cmd->add_option("--name", o->name, "Display name (default: the config's name:, else the id)");
    cmd->add_option("--idempotency-key", o->idempotency_key, "Makes retrying this submission safe");
    cmd->add_flag("--watch", o->watch, "Watch the experiment after submitting it");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("submit", [&] { return run_submit(*o); }); });
  }
  {
    auto o = std::make_shared<ListOptions>();
    auto* cmd = app.add_subcommand("list", "List experiments, newest first");
    cmd->add_option("--state", o->states, "Only these states (repeatable): QUEUED, TARGETMIX, ..., CANCELLED");
    cmd->add_option("--limit", o->limit, "At most this many")->check(CLI::Range(1, 100000))->capture_default_str();
    cmd->add_flag("--utc", o->utc, "Absolute UTC times instead of ages");
    cmd->add_flag("--watch", o->watch, "Refresh the list every --interval seconds until --timeout or Ctrl-C");
    cmd->add_option("--interval", o->interval_s, "Seconds between refreshes with --watch")
        ->check(CLI::Range(0.1, 3600.0))
        ->capture_default_str();
    cmd->add_option("--timeout", o->timeout_s, "Stop --watch after this many seconds (0: at Ctrl-C)")
        ->check(CLI::NonNegativeNumber)
        ->capture_default_str();
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("list", [&] { return run_list(*o); }); });
  }
  {
    auto o = std::make_shared<IdOptions>();
    auto* cmd = app.add_subcommand("status", "Show one experiment");
    cmd->add_option("id", o->id, "Experiment id")->required();
    cmd->add_flag("--utc", o->utc, "Absolute UTC times instead of ages");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("status", [&] { return run_status(*o); }); });
  }
  {
    auto o = std::make_shared<IdOptions>();
    auto* cmd = app.add_subcommand(
        "describe", "Everything about one experiment: status, every attempt's times (UTC), the effective config");
    cmd->add_option("id", o->id, "Experiment id")->required();
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("describe", [&] { return run_describe(*o); }); });
  }
  {
    auto o = std::make_shared<IdOptions>();
    auto* cmd = app.add_subcommand("watch", "Follow an experiment live until it ends (exit 0 when it SUCCEEDED)");
    cmd->add_option("id", o->id, "Experiment id")->required();
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] {
      exit_code = guarded("watch", [&] {
        auto client = connect(o->common);
        return run_watch(*client, o->id, o->common.json);
      });
    });
  }
  {
    auto o = std::make_shared<IdOptions>();
    auto* cmd = app.add_subcommand("cancel", "Cancel a queued or running experiment");
    cmd->add_option("id", o->id, "Experiment id")->required();
    cmd->add_option("--reason", o->reason, "Kept as the experiment's error");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("cancel", [&] { return run_cancel(*o); }); });
  }
  {
    auto o = std::make_shared<IdOptions>();
    auto* cmd = app.add_subcommand(
        "resume", "Continue a FAILED or CANCELLED experiment from its stage's newest valid checkpoint");
    cmd->add_option("id", o->id, "Experiment id")->required();
    cmd->add_option("--reason", o->reason, "Recorded with the resume");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("resume", [&] { return run_resume(*o); }); });
  }
  {
    auto o = std::make_shared<IdOptions>();
    auto* cmd = app.add_subcommand("results", "Print an experiment's results table (AP, NDS, closed gap)");
    cmd->add_option("id", o->id, "Experiment id (with --profile also a `toda run` results.json or its folder)")
        ->required();
    cmd->add_flag("--profile", o->profile,
                  "Where each stage's wall time went: data wait, copies, forward, backward, all-reduce, "
                  "optimizer, evaluation; samples/s and the GPU memory peak");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("results", [&] { return run_results(*o); }); });
  }
  {
    auto o = std::make_shared<WorkersOptions>();
    auto* cmd = app.add_subcommand("workers", "List the registered workers");
    cmd->add_flag("--all", o->all, "Include LOST workers");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("workers", [&] { return run_workers(*o); }); });
  }
  add_toolbox_commands(app, exit_code);
}

}  // namespace toda::client
