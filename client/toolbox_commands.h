// The operator's toolbox on the command line, beside control_commands.h:
//   toda logs EXP [--stage S] [--rank R] [--tail N] [--follow]
//   toda retry EXP [--reason R]          the same experiment again, from its first stage
//   toda resubmit EXP [--set k=v ...]    a new experiment from EXP's submitted config
//   toda delete EXP                      its record and its artifact folder
//   toda artifacts EXP [--download DIR]  its files; downloads checked by SHA-256
// Same flags and exit codes as the other control commands.
#pragma once

#include <CLI/CLI.hpp>

namespace toda::client {

// Adds the subcommands to `app`; a handler runs when its subcommand is given
// and sets `exit_code`.
void add_toolbox_commands(CLI::App& app, int& exit_code);

}  // namespace toda::client
