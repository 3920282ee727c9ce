// `toda completion bash|zsh`: a shell completion script made from the
// command tree itself (every command, nested command and option the binary
// has), so it never lags behind the CLI. Install with
//   source <(toda completion bash)            # bash, e.g. in ~/.bashrc
//   source <(toda completion zsh)             # zsh, e.g. in ~/.zshrc
// Words after a command complete to its options, then to file names.
#pragma once

#include <CLI/CLI.hpp>

#include <string>

namespace toda::client {

// The bash completion script for `app`'s command tree (internal commands,
// those in the empty group, are left out); zsh gets the same behind
// bashcompinit.
std::string completion_script(const CLI::App& app, const std::string& shell);

void add_completion_command(CLI::App& app, int& exit_code);

}  // namespace toda::client
