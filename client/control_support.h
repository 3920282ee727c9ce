// What every control command (control_commands.h, toolbox_commands.h)
// shares: the common flags, the connection, the exit-code conventions, and
// how times, states and JSON are printed.
#pragma once

#include <CLI/CLI.hpp>
#include <google/protobuf/message.h>

#include <cstdint>
#include <exception>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "client/coordinator_client.h"
#include "client/security_flags.h"

namespace toda::client {

// Flags every control command shares.
struct ControlOptions {
  std::string coordinator = default_coordinator_address();
  bool json = false;
  double connect_timeout_s = 3.0;
  SecurityFlags security;
};

// --coordinator, --json, --connect-timeout and the security flags.
void add_common(CLI::App* cmd, ControlOptions& o);

std::unique_ptr<CoordinatorClient> connect(const ControlOptions& o);

// Runs a command body with the exit-code conventions of control_commands.h:
// 2 when the coordinator cannot be reached, 1 for a refused call or any
// other error (one line on stderr naming the command).
template <typename Body>
int guarded(const char* command, Body&& body) {
  try {
    return body();
  } catch (const CoordinatorUnreachable& e) {
    std::cerr << "toda " << command << ": " << e.what()
              << "; start one with `toda coordinator` or point --coordinator / TODA_COORDINATOR at it\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "toda " << command << ": " << e.what() << "\n";
    return 1;
  }
}

// The proto3 JSON mapping, field names as in the .proto.
std::string to_json(const google::protobuf::Message& m, bool pretty = true);

std::int64_t now_ms();
// "42s", "3m05s", "2h10m"; "?" for a negative or non-finite value.
std::string duration_text(double seconds);
// "3m05s ago"; "-" for 0.
std::string age_text(std::int64_t unix_ms);
// "2026-12-20T05:40:12.345Z"; "-" for 0 (not yet).
std::string utc_text(std::int64_t unix_ms);
// A time as the commands print it: absolute UTC with --utc, else its age.
std::string time_text(std::int64_t unix_ms, bool utc);
// "pending", "running", ...; "-" for none.
const char* attempt_text(v1::AttemptStatus s);
// "1.5 MiB", "812 B".
std::string byte_text(std::int64_t bytes);

// Prints rows as aligned columns (text_table.h).
void print_table(const std::vector<std::vector<std::string>>& rows);

}  // namespace toda::client
