// sparsecap-footprint: the memory footprint of the board's start-up and frame loop.
//
// Counts every heap allocation (glibc malloc and friends are interposed, so Eigen's and
// operator new's are seen too) while the blob is opened and the reconstructor initialised
// (start-up) and while the frame loop runs (must be zero); runs the loop on a stack of its own,
// painted beforehand, to find the loop's stack high-water mark; reads the process's resident
// memory and the resident part of the blob mapping (/proc/self/status, /proc/self/smaps).
// Single-threaded, so it runs under qemu-user too (scripts/footprint.sh).
//
//   sparsecap-footprint --db db.blob --manifest ../shared/mocap/clips.tsv [--frames 2000] [--verify full]
#include <CLI/CLI.hpp>

#include <ucontext.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "sparsecap/core/reconstructor.h"
#include "sparsecap/eval/evaluate.h"
#include "sparsecap/eval/simulated_take.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/tools/clip_manifest.h"

// Last: it defines the counting malloc family, which the headers above must declare first.
#include "sparsecap/bench/heap_counter.h"

namespace {

using namespace sparsecap;

// A field of /proc/self/status in kB ("VmRSS", "VmHWM"); -1 when absent.
long status_kb(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::size_t n = std::strlen(field);
  while (std::getline(in, line)) {
    if (line.compare(0, n, field) == 0 && line.size() > n && line[n] == ':') return std::atol(line.c_str() + n + 1);
  }
  return -1;
}

// Resident kB of the mappings of the file at path (/proc/self/smaps); -1 when not listed.
long mapping_rss_kb(const std::string& path) {
  std::ifstream in("/proc/self/smaps");
  std::string line;
  bool inside = false, found = false;
  long total = 0;
  while (std::getline(in, line)) {
    // A mapping's header line starts with its address range "start-end"; field lines with "Name:".
    const std::string first = line.substr(0, line.find(' '));
    const bool header =
        first.find('-') != std::string::npos && first.find_first_not_of("0123456789abcdef-") == std::string::npos;
    if (header) {
      inside = line.size() >= path.size() && line.compare(line.size() - path.size(), path.size(), path) == 0;
      found = found || inside;
    } else if (inside && line.compare(0, 4, "Rss:") == 0) {
      total += std::atol(line.c_str() + 4);
    }
  }
  return found ? total : -1;
}

// The frame loop, run on its own painted stack.
struct Loop {
  Reconstructor* reconstructor = nullptr;
  const eval::EvalTake* take = nullptr;
  int frames = 0;
  int failures = 0;
};
Loop* g_loop = nullptr;
ucontext_t g_main_context, g_loop_context;
constexpr std::size_t kLoopStackBytes = 1 << 20;
constexpr unsigned char kPaint = 0xa5;

void run_loop() {
  Loop& l = *g_loop;
  ReconstructedFrame out;
  std::size_t index = l.take->first_scored;
  for (int f = 0; f < l.frames; ++f) {
    if (index == l.take->frames.size()) {
      l.reconstructor->reset();
      index = 0;
    }
    if (l.reconstructor->step(l.take->frames[index++], &out) != Result::ok) ++l.failures;
  }
}

int run(const std::string& db_path, const std::string& manifest_path, const std::string& input_clip, int frames,
        BlobVerifyLevel verify) {
  const long rss_start = status_kb("VmRSS");
  platform::Database db;
  Reconstructor reconstructor;
  ReconstructorConfig config;  // the defaults: the paper's KCCA pipeline, k = 8
  Result opened = Result::ok;
  platform::DatabaseOpenOptions open_options;
  open_options.verify_level = verify;
  const heap_counter::Counted open_heap = heap_counter::count([&] { opened = db.open(db_path.c_str(), open_options); });
  if (failed(opened)) {
    std::fprintf(stderr, "sparsecap-footprint: %s: cannot open (%s)\n", db_path.c_str(), describe(opened));
    return 1;
  }
  const long rss_open = status_kb("VmRSS");
  const long blob_open = mapping_rss_kb(db_path);
  Result initialised = Result::ok;
  const heap_counter::Counted init_heap =
      heap_counter::count([&] { initialised = reconstructor.init(db.view(), config); });
  if (failed(initialised)) {
    std::fprintf(stderr, "sparsecap-footprint: the reconstructor rejected the blob (%s)\n", describe(initialised));
    return 1;
  }
  const long rss_init = status_kb("VmRSS");

  // Host-side input (not counted): a shared clip played by simulated trackers, as the bench does.
  const tools::ClipManifestResult read = tools::read_clip_manifest(manifest_path);
  if (!read.ok()) {
    std::fprintf(stderr, "sparsecap-footprint: %s\n", read.error->format(manifest_path).c_str());
    return 1;
  }
  const tools::ClipManifestEntry* clip = nullptr;
  for (const auto& e : read.manifest.clips) clip = e.path == input_clip ? &e : clip;
  if (clip == nullptr) {
    std::fprintf(stderr, "sparsecap-footprint: the manifest has no clip %s\n", input_clip.c_str());
    return 1;
  }
  const sim::SimulationSource source =
      sim::load_simulation_source(clip->file, clip->metres_per_unit(), clip->true_fps, clip->frame0_is_tpose);
  const eval::EvalTake take = eval::simulated_take(db.view(), source, 60.0, {}, input_clip, "footprint", nullptr,
                                                   eval::CalibrationProtocol::kMark);
  // The T-pose hold first, on the ordinary stack (not measured).
  {
    ReconstructedFrame out;
    for (std::size_t i = 0; i < take.first_scored; ++i) (void)reconstructor.step(take.frames[i], &out);
  }

  std::vector<unsigned char> stack(kLoopStackBytes, kPaint);
  Loop loop{&reconstructor, &take, frames, 0};
  g_loop = &loop;
  getcontext(&g_loop_context);
  g_loop_context.uc_stack.ss_sp = stack.data();
  g_loop_context.uc_stack.ss_size = stack.size();
  g_loop_context.uc_link = &g_main_context;
  makecontext(&g_loop_context, run_loop, 0);
  const heap_counter::Counted loop_heap = heap_counter::count([&] { swapcontext(&g_main_context, &g_loop_context); });
  std::size_t untouched = 0;
  while (untouched < stack.size() && stack[untouched] == kPaint) ++untouched;
  const std::size_t stack_high_water = stack.size() - untouched;
  const long rss_loop = status_kb("VmRSS");
  const long blob_loop = mapping_rss_kb(db_path);

  std::printf("footprint: %s, %u poses (%.1f MB mapped, %s verification), KCCA k = %d, %d frames of %s\n",
              db_path.c_str(), db.view().pose_count(), static_cast<double>(db.view().bytes().size()) / 1e6,
              verify == BlobVerifyLevel::kFull ? "full" : "structure", config.k, frames, input_clip.c_str());
  std::printf("  heap at start-up: open %lld B in %ld allocations, init %lld B in %ld allocations, total %lld B\n",
              open_heap.bytes, open_heap.allocations, init_heap.bytes, init_heap.allocations,
              open_heap.bytes + init_heap.bytes);
  std::printf("  heap in the frame loop: %lld B in %ld allocations (%d failed steps)\n", loop_heap.bytes,
              loop_heap.allocations, loop.failures);
  std::printf("  stack high-water mark of the frame loop: %zu B\n", stack_high_water);
  std::printf(
      "  resident (VmRSS): start %ld kB, blob open %ld kB, initialised %ld kB, after the loop %ld kB; peak (VmHWM) %ld "
      "kB\n",
      rss_start, rss_open, rss_init, rss_loop, status_kb("VmHWM"));
  std::printf("  of which private (RssAnon) %ld kB and file pages (RssFile) %ld kB after the loop\n",
              status_kb("RssAnon"), status_kb("RssFile"));
  std::printf("  resident part of the blob mapping: after open %ld kB, after the loop %ld kB\n", blob_open, blob_loop);
  return loop_heap.allocations == 0 && loop.failures == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  std::string db, manifest = SPARSECAP_DEFAULT_MANIFEST, input = "cmu-daz/135/martial_04.bvh";
  int frames = 2000;
  std::string verify = "structure";
  CLI::App app{"sparsecap-footprint: heap, stack and resident memory of start-up and the frame loop"};
  app.add_option("--db", db, "Database blob")->required();
  app.add_option("--manifest", manifest, "The shared clips' manifest (clips.tsv)")->capture_default_str();
  app.add_option("--input", input, "The clip the simulated trackers play (manifest path)")->capture_default_str();
  app.add_option("--frames", frames, "Frames of the measured loop")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--verify", verify, "Blob verification at open: structure (the board's) or full (every checksum)")
      ->check(CLI::IsMember({"structure", "full"}))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    return run(db, manifest, input, frames, verify == "full" ? BlobVerifyLevel::kFull : BlobVerifyLevel::kStructure);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sparsecap-footprint: %s\n", e.what());
    return 1;
  }
}
