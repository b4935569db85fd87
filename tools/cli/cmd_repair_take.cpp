// sparsecap-tool repair-take FILE...: makes the Frames: count of a take cut by a crash or a
// power cut equal its complete frame lines (tools/bvh bvh_repair.h), so that every BVH tool
// reads all of it.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "sparsecap/tools/bvh_repair.h"

namespace sparsecap::cli {
namespace {

int run_repair_take(const std::vector<std::string>& files) {
  int failures = 0;
  for (const std::string& file : files) {
    tools::BvhRepairReport report;
    if (const auto error = tools::repair_bvh_take(file, &report)) {
      std::fprintf(stderr, "%s\n", error->format(file).c_str());
      ++failures;
      continue;
    }
    if (!report.changed) {
      std::printf("%s: Frames: %lld, as many complete frame lines: nothing to repair\n", file.c_str(),
                  static_cast<long long>(report.frame_lines));
      continue;
    }
    std::printf("%s: Frames: %lld -> %lld (the complete frame lines)", file.c_str(),
                static_cast<long long>(report.header_frame_count), static_cast<long long>(report.frame_lines));
    if (report.dropped_tail_bytes > 0) {
      std::printf(", dropped an incomplete last line of %llu bytes",
                  static_cast<unsigned long long>(report.dropped_tail_bytes));
    }
    std::printf(", %s\n", report.in_place ? "rewritten in place" : "written to a copy renamed over the file");
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace

void add_repair_take_command(CLI::App& app, int& exit_status) {
  auto files = std::make_shared<std::vector<std::string>>();
  CLI::App* command = app.add_subcommand(
      "repair-take",
      "Rewrite the Frames: count of BVH takes cut by a crash or power cut to their complete frame lines");
  command->add_option("files", *files, "BVH takes to repair")->required();
  command->callback([files, &exit_status] { exit_status = run_repair_take(*files); });
}

}  // namespace sparsecap::cli
