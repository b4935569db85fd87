// sparsecap-tool bench: per-stage frame time of every method on real sensor input, for several
// database sizes (tools/bench/frame_bench.h).
#include <fstream>
#include <memory>

#include "commands.h"
#include "sparsecap/bench/frame_bench.h"

namespace sparsecap::cli {

void add_bench_command(CLI::App& app, int& exit_status) {
  auto o = std::make_shared<bench::FrameBenchOptions>();
  o->manifest = SPARSECAP_DEFAULT_MANIFEST;
  auto json = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("bench", "Frame benchmark: per-stage time of every method, database sizes, k");
  cmd->add_option("--manifest", o->manifest, "The shared clips' manifest (clips.tsv)")->capture_default_str();
  cmd->add_option("--sizes", o->sizes, "Database sizes in poses, baked from the shared clips and cached")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--db", o->blobs, "Existing blob(s) to use instead of baking; repeatable");
  cmd->add_option("--train", o->train_includes, "Clips baked into the databases (manifest path globs)")->delimiter(',');
  cmd->add_option("--train-exclude", o->train_excludes,
                  "Clips left out of the databases (default: the dev split's tests)")
      ->delimiter(',');
  cmd->add_option("--db-dir", o->db_dir, "Where baked databases are kept between runs")->capture_default_str();
  cmd->add_option("--input", o->input_clip, "The clip the simulated trackers play (manifest path)")
      ->capture_default_str();
  cmd->add_option("--rate", o->rate_hz, "Rate the input is played at, Hz")->check(CLI::PositiveNumber);
  cmd->add_option("--methods", o->methods, "Methods: ik,nn,blend,linear,kcca,kcca-global,krr")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--k", o->ks, "Neighbour counts")->delimiter(',')->check(CLI::Range(1, 32))->capture_default_str();
  cmd->add_option("--frames", o->frames, "Frames measured per run")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--knn-leaves", o->knn_leaves,
                  "kd-tree leaves visited per query (0 = exact; default: the reconstructor's)");
  cmd->add_flag(
      "--callgrind", o->callgrind,
      "Run under callgrind (scripts/frame-instructions.sh): instrument only the measured frames, time nothing");
  cmd->add_option("--json", *json, "Write the rows as JSON");
  cmd->callback([o, json, &exit_status] {
    exit_status = run_reporting_errors("bench", [&] {
      const std::vector<bench::StageRow> rows = bench::run_frame_bench(*o);
      if (o->callgrind) return 0;
      bench::print_frame_bench(rows, stdout);
      if (!json->empty()) {
        std::ofstream file(*json);
        file << bench::stage_rows_to_json(rows);
        if (!file) throw std::runtime_error("cannot write " + *json);
      }
      return 0;
    });
  });
}

}  // namespace sparsecap::cli
