#include "client/toolbox_commands.h"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <stdexcept>

#include "client/control_support.h"
#include "server/artifact_files.h"
#include "server/experiment_state.h"

namespace toda::client {

namespace {

namespace fs = std::filesystem;

struct LogsOptions {
  ControlOptions common;
  std::string id;
  std::string stage;
  std::optional<int> rank;
  int tail = 0;
  bool follow = false;
};

// "2026-12-20T07:41:02.120Z  targetmix g0 trainer r1  info  message"
std::string log_line_text(const v1::LogLine& l) {
  return utc_text(l.time_unix_ms()) + "  " + server::stage_name(l.stage()) + " g" + std::to_string(l.generation()) +
         " " + l.role() + " r" + std::to_string(l.rank()) + "  " + l.level() + "  " + l.text();
}

int run_logs(const LogsOptions& o) {
  v1::StreamLogsRequest request;
  request.set_id(o.id);
  if (!o.stage.empty()) {
    const auto stage = server::parse_stage(o.stage);
    if (!stage) throw std::invalid_argument("--stage '" + o.stage + "' is not a stage (targetmix, pseudo_label, advmix, evaluate)");
    request.set_stage(*stage);
  }
  if (o.rank) request.set_rank(*o.rank);
  request.set_tail(o.tail);
  request.set_follow(o.follow);
  auto client = connect(o.common);
  std::int64_t dropped = 0;
  client->logs(request, [&](const v1::LogBatch& batch) {
    dropped = batch.dropped_lines();
    for (const auto& line : batch.lines()) {
      std::cout << (o.common.json ? to_json(line, false) : log_line_text(line)) << "\n";
    }
    std::cout.flush();
  });
  if (dropped > 0) {
    std::cerr << "toda logs: " << dropped << " line(s) of " << o.id
              << " were dropped (the coordinator keeps the newest lines of each experiment, and a worker drops "
                 "lines while its queue is full)\n";
  }
  return 0;
}

struct RetryOptions {
  ControlOptions common;
  std::string id;
  std::string reason;
};

int run_retry(const RetryOptions& o) {
  auto client = connect(o.common);
  const auto e = client->retry(o.id, o.reason);
  if (o.common.json) {
    std::cout << to_json(e) << "\n";
  } else {
    std::cout << e.id() << "  " << server::state_name(e.state()) << "  (stage " << server::stage_name(e.current_stage())
              << ", attempt g" << e.generation() << " " << attempt_text(e.attempt_status()) << ", from the start)\n";
  }
  return 0;
}

struct ResubmitOptions {
  ControlOptions common;
  std::string id;
  std::vector<std::string> overrides;
  std::string name;
  std::string idempotency_key;
};

int run_resubmit(const ResubmitOptions& o) {
  v1::ResubmitExperimentRequest request;
  request.set_id(o.id);
  for (const auto& s : o.overrides) request.add_overrides(s);
  request.set_name(o.name);
  request.set_idempotency_key(o.idempotency_key);
  auto client = connect(o.common);
  const auto response = client->resubmit(request);
  const auto& e = response.experiment();
  if (o.common.json) {
    std::cout << to_json(response) << "\n";
  } else {
    std::cout << e.id() << "  " << e.name() << "  " << server::state_name(e.state()) << "  (resubmitted from "
              << o.id << (response.created() ? "" : "; already submitted with this idempotency key") << ")\n";
  }
  return 0;
}

struct IdOnlyOptions {
  ControlOptions common;
  std::string id;
};

int run_delete(const IdOnlyOptions& o) {
  auto client = connect(o.common);
  const auto r = client->remove(o.id);
  if (o.common.json) {
    std::cout << to_json(r) << "\n";
  } else {
    std::cout << r.id() << " deleted (" << r.removed_files() << " artifact file(s), " << byte_text(r.removed_bytes())
              << ")\n";
  }
  return 0;
}

const char* kind_text(int kind) {
  switch (kind) {
    case v1::ARTIFACT_KIND_CHECKPOINT: return "checkpoint";
    case v1::ARTIFACT_KIND_PSEUDO_LABELS: return "pseudo_labels";
    case v1::ARTIFACT_KIND_RESULTS: return "results";
    default: return "other";
  }
}

struct ArtifactsOptions {
  ControlOptions common;
  std::string id;
  std::string download_dir;
  std::vector<std::string> paths;  // only these (default: every file)
};

// Downloads one file into `dir` (its relative path kept): written to a
// ".part" file, checked against the size and SHA-256 the coordinator sent,
// then renamed into place. Returns its size.
std::int64_t download_file(CoordinatorClient& client, const std::string& id, const v1::ArtifactFile& file,
                           const fs::path& dir) {
  const fs::path relative(file.path());
  for (const auto& part : relative) {
    if (part == ".." || relative.is_absolute()) {
      throw std::runtime_error("the coordinator named the artifact '" + file.path() + "', outside the folder");
    }
  }
  const fs::path target = dir / relative;
  fs::create_directories(target.parent_path());
  const fs::path part = target.string() + ".part";
  std::ofstream out(part, std::ios::binary | std::ios::trunc);
  if (!out) throw std::runtime_error("cannot write '" + part.string() + "'");
  server::Sha256 digest;
  std::int64_t received = 0, expected = -1;
  std::string sent_digest;
  try {
    client.download(id, file.path(), [&](const v1::ArtifactChunk& chunk) {
      if (chunk.offset() != received) {
        throw std::runtime_error(file.path() + ": a chunk at offset " + std::to_string(chunk.offset()) +
                                 " came after " + std::to_string(received) + " bytes");
      }
      if (received == 0 && expected < 0) expected = chunk.size_bytes();
      out.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
      digest.update(chunk.data().data(), chunk.data().size());
      received += static_cast<std::int64_t>(chunk.data().size());
      if (chunk.last()) sent_digest = chunk.sha256();
    });
    out.close();
    if (!out) throw std::runtime_error("writing '" + part.string() + "' failed");
    const std::string got = digest.hex();
    if (sent_digest.empty()) throw std::runtime_error(file.path() + ": the download ended without its checksum");
    if (got != sent_digest) {
      throw std::runtime_error(file.path() + ": SHA-256 " + got + " of the bytes received, the coordinator sent " +
                               sent_digest);
    }
    if (expected >= 0 && received != expected) {
      throw std::runtime_error(file.path() + ": " + std::to_string(received) + " bytes received of " +
                               std::to_string(expected) + " (the file changed during the download?)");
    }
    fs::rename(part, target);
  } catch (...) {
    std::error_code ec;
    fs::remove(part, ec);
    throw;
  }
  return received;
}

int run_artifacts(const ArtifactsOptions& o) {
  auto client = connect(o.common);
  const auto listing = client->artifacts(o.id);
  std::vector<v1::ArtifactFile> files;
  for (const auto& f : listing.files()) {
    if (o.paths.empty() || std::find(o.paths.begin(), o.paths.end(), f.path()) != o.paths.end()) files.push_back(f);
  }
  for (const auto& p : o.paths) {
    if (std::none_of(files.begin(), files.end(), [&](const auto& f) { return f.path() == p; })) {
      throw std::invalid_argument("--path '" + p + "' is not one of " + o.id + "'s artifacts (toda artifacts " +
                                  o.id + " lists them)");
    }
  }
  if (o.download_dir.empty()) {
    if (o.common.json) {
      std::cout << to_json(listing) << "\n";
      return 0;
    }
    std::vector<std::vector<std::string>> rows = {{"PATH", "KIND", "STAGE", "STEP", "SIZE", "MODIFIED"}};
    for (const auto& f : files) {
      rows.push_back({f.path(), kind_text(f.kind()),
                      f.stage() == v1::STAGE_UNSPECIFIED
                          ? "-"
                          : std::string(server::stage_name(f.stage())) + " g" + std::to_string(f.generation()),
                      f.step() > 0 ? std::to_string(f.step()) : "-", byte_text(f.size_bytes()),
                      utc_text(f.modified_unix_ms())});
    }
    print_table(rows);
    std::cout << files.size() << " file(s), " << byte_text(listing.total_bytes()) << " in " << listing.root() << "\n";
    return 0;
  }
  std::int64_t bytes = 0;
  for (const auto& f : files) {
    bytes += download_file(*client, o.id, f, o.download_dir);
    if (!o.common.json) std::cout << f.path() << "  " << byte_text(f.size_bytes()) << "  sha256 ok\n";
  }
  std::cout << "downloaded " << files.size() << " file(s), " << byte_text(bytes) << " to " << o.download_dir << "\n";
  return 0;
}

}  // namespace

void add_toolbox_commands(CLI::App& app, int& exit_code) {
  {
    auto o = std::make_shared<LogsOptions>();
    auto* cmd = app.add_subcommand("logs", "Print the log lines an experiment's workers sent (oldest first)");
    cmd->add_option("id", o->id, "Experiment id")->required();
    cmd->add_option("--stage", o->stage, "Only this stage's lines: targetmix, pseudo_label, advmix, evaluate");
    cmd->add_option("--rank", o->rank, "Only this rank's lines (a trainer's rank, an augmenter's index)")
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--tail", o->tail, "Only the newest N lines (0: all)")->check(CLI::NonNegativeNumber);
    cmd->add_flag("--follow,-f", o->follow, "Keep printing new lines until the experiment ends");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("logs", [&] { return run_logs(*o); }); });
  }
  {
    auto o = std::make_shared<RetryOptions>();
    auto* cmd = app.add_subcommand(
        "retry", "Run a FAILED or CANCELLED experiment again from its first stage (no earlier checkpoint is used)");
    cmd->add_option("id", o->id, "Experiment id")->required();
    cmd->add_option("--reason", o->reason, "Recorded with the retry");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("retry", [&] { return run_retry(*o); }); });
  }
  {
    auto o = std::make_shared<ResubmitOptions>();
    auto* cmd = app.add_subcommand("resubmit", "Submit a new experiment from an earlier one's submitted config");
    cmd->add_option("id", o->id, "Experiment id whose config is taken")->required();
    cmd->add_option("--set", o->overrides, "Override a config key: dotted.key=value (repeatable; after the earlier ones)");
    cmd->add_option("--name", o->name, "Display name (default: the earlier experiment's)");
    cmd->add_option("--idempotency-key", o->idempotency_key, "Makes retrying this resubmission safe");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("resubmit", [&] { return run_resubmit(*o); }); });
  }
  {
    auto o = std::make_shared<IdOnlyOptions>();
    auto* cmd = app.add_subcommand("delete", "Delete a finished experiment: its record and its artifact folder");
    cmd->add_option("id", o->id, "Experiment id")->required();
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("delete", [&] { return run_delete(*o); }); });
  }
  {
    auto o = std::make_shared<ArtifactsOptions>();
    auto* cmd = app.add_subcommand("artifacts", "List an experiment's checkpoints, results and pseudo-labels, or download them");
    cmd->add_option("id", o->id, "Experiment id")->required();
    cmd->add_option("--download", o->download_dir, "Download the files into this folder (SHA-256 checked)");
    cmd->add_option("--path", o->paths, "Only this file (repeatable; a PATH of the listing)");
    add_common(cmd, o->common);
    cmd->callback([o, &exit_code] { exit_code = guarded("artifacts", [&] { return run_artifacts(*o); }); });
  }
}

}  // namespace toda::client
