// sparsecap-tool: host-side commands (BVH inspection, database bake, evaluation, IS-900 emulator).
#include <cstdio>
#include <exception>

#include "commands.h"

int main(int argc, char** argv) {
  CLI::App app{"sparsecap-tool: host-side tools of sparsecap (motion database, BVH, evaluation)"};
  app.require_subcommand(1);
  int exit_status = 0;
  sparsecap::cli::add_bvh_info_command(app, exit_status);
  sparsecap::cli::add_inspect_command(app, exit_status);
  sparsecap::cli::add_bake_command(app, exit_status);
  sparsecap::cli::add_eval_command(app, exit_status);
  sparsecap::cli::add_sim_is900_command(app, exit_status);
  sparsecap::cli::add_bench_command(app, exit_status);
  sparsecap::cli::add_take_accuracy_command(app, exit_status);
  sparsecap::cli::add_synth_clip_command(app, exit_status);
  sparsecap::cli::add_repair_take_command(app, exit_status);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sparsecap-tool: %s\n", e.what());
    return 1;
  } catch (...) {
    std::fprintf(stderr, "sparsecap-tool: unexpected error\n");
    return 1;
  }
  return exit_status;
}
