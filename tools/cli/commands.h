// Subcommands of sparsecap-tool. Each add_*_command registers one subcommand on app; its
// callback stores the process exit status (0 success, non-zero failure) in exit_status and
// prints its own errors to stderr.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

namespace sparsecap::cli {

void add_bvh_info_command(CLI::App& app, int& exit_status);
void add_inspect_command(CLI::App& app, int& exit_status);
void add_bake_command(CLI::App& app, int& exit_status);
void add_eval_command(CLI::App& app, int& exit_status);
void add_sim_is900_command(CLI::App& app, int& exit_status);
void add_bench_command(CLI::App& app, int& exit_status);
void add_take_accuracy_command(CLI::App& app, int& exit_status);
void add_synth_clip_command(CLI::App& app, int& exit_status);
void add_repair_take_command(CLI::App& app, int& exit_status);

/// Runs a subcommand's body: its exit status, or 1 after printing "sparsecap-tool NAME: what"
/// when it throws.
template <class Run>
int run_reporting_errors(const char* name, Run&& run) {
  try {
    return run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sparsecap-tool %s: %s\n", name, e.what());
    return 1;
  }
}

}  // namespace sparsecap::cli
