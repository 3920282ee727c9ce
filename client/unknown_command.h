// What `toda` says for a command it does not have: CLI11 alone answers
// "A subcommand is required" (exit 106) to `toda logz`, which reads as if
// the command were missing rather than wrong. check_command_name looks at
// the first word before CLI11 parses and, when it is not one of the app's
// commands, returns the message to print: the unknown word and, when one
// is close enough to be a typo, the closest known command.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>
#include <string>
#include <vector>

namespace toda::client {

// The app's commands a user may type: every direct subcommand but the
// internal ones (those in the empty group).
std::vector<const CLI::App*> public_commands(const CLI::App& app);

// Levenshtein distance (insert, delete, substitute; each 1).
std::size_t edit_distance(const std::string& a, const std::string& b);

// The candidate nearest to `word`, when it is at most max(1, |word| / 3)
// edits away (ties: the first in `candidates`); std::nullopt otherwise.
std::optional<std::string> closest_command(const std::string& word, const std::vector<std::string>& candidates);

// argv[1] when it names no command of `app` (options, "--help" and an
// empty command line pass): "toda: unknown command 'logz'. Did you mean
// 'logs'? (toda --help lists the commands)". std::nullopt when argv[1] is
// a command or an option.
std::optional<std::string> check_command_name(const CLI::App& app, int argc, const char* const* argv);

}  // namespace toda::client
