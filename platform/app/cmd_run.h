// The `run` subcommand of the sparsecap program.
#pragma once

#include <CLI/CLI.hpp>

namespace sparsecap::app {

/// Adds `sparsecap run` to app; its callback stores the daemon's exit status in *exit_status.
void add_run_command(CLI::App& app, int* exit_status);

}  // namespace sparsecap::app
