// Subcommands of sparsecap-tool. Each add_*_command registers one subcommand on app; its
// callback stores the process exit status (0 success, non-zero failure) in exit_status and
// prints its own errors to stderr.
#pragma once

#include <CLI/CLI.hpp>

namespace sparsecap::cli {

void add_bvh_info_command(CLI::App& app, int& exit_status);
void add_inspect_command(CLI::App& app, int& exit_status);
void add_bake_command(CLI::App& app, int& exit_status);
void add_eval_command(CLI::App& app, int& exit_status);

}  // namespace sparsecap::cli
