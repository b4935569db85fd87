#include "sparsecap/bench/frame_bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <sstream>
#include <stdexcept>

#include <sched.h>

#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define SPARSECAP_HAVE_CALLGRIND 1
#else
#define SPARSECAP_HAVE_CALLGRIND 0
#endif

#include "sparsecap/bake/bake.h"
#include "sparsecap/core/reconstructor.h"
#include "sparsecap/eval/evaluate.h"
#include "sparsecap/eval/simulated_take.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/clip_manifest.h"
#include "sparsecap/tools/json_rows.h"

namespace sparsecap::bench {
namespace {

using Clock = std::chrono::steady_clock;

// References the whole-frame time is compared with (docs/results.md, "Frame time").
constexpr double kSeedPaperFrameUs = 12500.0;   // 80 fps, 2013 Core i7, databases up to 47k poses
constexpr double kIs900PeriodUs = 1e6 / 180.0;  // one IS-900 update at 180 Hz
constexpr const char* kStages[] = {"features", "knn", "model", "pose", "filter", "ik", "frame"};
constexpr int kStageCount = 7;

// Augmentations tried in order when the clips alone hold too few poses: (mirror, speeds).
struct Augmentation {
  bool mirror;
  std::vector<double> speeds;
};
const std::vector<Augmentation>& augmentations() {
  static const std::vector<Augmentation> list{
      {false, {1.0}},
      {true, {1.0}},
      {true, {0.8, 0.9, 1.0, 1.1, 1.25}},
      {true, {0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.4}},
      {true, {0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0, 1.1, 1.25, 1.4}},
  };
  return list;
}

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double rank = std::ceil(p * static_cast<double>(values.size())) - 1.0;
  const auto i = static_cast<std::size_t>(std::clamp(rank, 0.0, static_cast<double>(values.size() - 1)));
  return values[i];
}

std::string join(const std::vector<std::string>& parts) {
  std::string out;
  for (const std::string& p : parts) out += p + "|";
  return out;
}

// The blob file of a database of `poses` poses baked from the options' clips: reused when it
// exists and verifies, baked (and written atomically) otherwise.
std::string baked_database(const FrameBenchOptions& o, const tools::ClipManifest& manifest, std::uint32_t poses) {
  const std::size_t key = std::hash<std::string>{}(join(o.train_includes) + "#" + join(o.train_excludes));
  char name[96];
  std::snprintf(name, sizeof name, "bench-%u-%016zx-krr.blob", poses, key);  // with the global model
  const std::filesystem::path path = std::filesystem::path(o.db_dir) / name;
  if (std::filesystem::exists(path)) {
    platform::Database db;
    if (succeeded(db.open(path.c_str()))) return path.string();
  }
  const std::vector<bake::BakeSource> sources = bake::select_sources(manifest, o.train_includes, o.train_excludes);
  // Poses of one copy at the database rate, from the manifest's frame counts.
  double one_copy = 0.0;
  for (const tools::ClipManifestEntry& e : manifest.clips) {
    if (std::none_of(sources.begin(), sources.end(), [&](const bake::BakeSource& s) { return s.name == e.path; }))
      continue;
    const double fps = e.true_fps > 0.0 ? e.true_fps : (e.header_fps > 0.0 ? e.header_fps : o.rate_hz);
    one_copy += std::max(0, e.frames - 10) * o.rate_hz / fps;
  }
  bake::BakeOptions bake_options;
  bake_options.rate_hz = o.rate_hz;
  bake_options.max_poses = poses;
  bake_options.fit_global_model = true;  // for krr (2,000 random features, as `bake` does)
  for (const Augmentation& a : augmentations()) {
    double copies = 0.0;
    for (double s : a.speeds) copies += 1.0 / s;
    bake_options.mirror = a.mirror;
    bake_options.speeds = a.speeds;
    if (one_copy * copies * (a.mirror ? 2.0 : 1.0) >= 1.05 * poses) break;
  }
  if (o.verbose) {
    std::printf("bench: baking %u poses from %zu clips (mirror %s, %zu speeds) into %s\n", poses, sources.size(),
                bake_options.mirror ? "on" : "off", bake_options.speeds.size(), path.c_str());
    std::fflush(stdout);
  }
  std::filesystem::create_directories(o.db_dir);
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(sources, bake_options, &report);
  tools::write_blob_file(path.string(), bytes);
  if (o.verbose) std::printf("bench: %zu poses baked\n", report.poses);
  return path.string();
}

// Times of every measured frame of one run, per stage (kStages order).
struct RunTimes {
  std::array<std::vector<double>, kStageCount> us;
};

RunTimes run_one(const FrameBenchOptions& o, const BlobView& view, const eval::EvalTake& take,
                 const ReconstructorConfig& config) {
  Reconstructor reconstructor;
  if (failed(reconstructor.init(view, config))) {
    throw std::runtime_error(std::string("the reconstructor rejected method ") + method_name(config.method));
  }
  RunTimes times;
  for (auto& v : times.us) v.reserve(static_cast<std::size_t>(o.frames));
  ReconstructedFrame out;
  std::size_t index = 0;
  const std::size_t first = std::min(take.first_scored, take.frames.size() - 1);
  const auto step = [&](std::size_t i) {
    if (failed(reconstructor.step(take.frames[i], &out))) {
      throw std::runtime_error("the reconstruction failed at step " + std::to_string(i));
    }
  };
  for (; index < first; ++index) step(index);  // the T-pose hold: not measured
  if (o.callgrind) {
    // Only the measured frames are instrumented; the bench reads no clock in the window.
#if SPARSECAP_HAVE_CALLGRIND
    CALLGRIND_START_INSTRUMENTATION;
#endif
    for (int f = 0; f < o.frames; ++f) {
      if (index == take.frames.size()) {
        reconstructor.reset();
        index = 0;
      }
      step(index++);
    }
#if SPARSECAP_HAVE_CALLGRIND
    CALLGRIND_STOP_INSTRUMENTATION;
#endif
    return times;
  }
  for (int f = 0; f < o.frames; ++f) {
    if (index == take.frames.size()) {
      // The clip is over: start it again (its hold is then measured too, as a live take would be).
      reconstructor.reset();
      index = 0;
    }
    const auto start = Clock::now();
    step(index++);
    const double frame_us = std::chrono::duration<double, std::micro>(Clock::now() - start).count();
    const StageTimes& t = out.times;
    const double stages[kStageCount] = {t.features_us, t.knn_us, t.model_us, t.pose_us, t.filter_us, t.ik_us, frame_us};
    for (int s = 0; s < kStageCount; ++s) times.us[static_cast<std::size_t>(s)].push_back(stages[s]);
  }
  return times;
}

}  // namespace

std::vector<StageRow> run_frame_bench(const FrameBenchOptions& o) {
  if (o.frames < 1) throw std::runtime_error("--frames must be at least 1");
  const tools::ClipManifestResult read = tools::read_clip_manifest(o.manifest);
  if (!read.ok()) throw std::runtime_error(read.error->format(o.manifest));
  const tools::ClipManifest& manifest = read.manifest;
  std::vector<ReconstructionMethod> methods;
  for (const std::string& m : o.methods) {
    ReconstructionMethod method{};
    if (!parse_method(m.c_str(), &method)) throw std::runtime_error("unknown method '" + m + "'");
    methods.push_back(method);
  }
  const auto clip = std::find_if(manifest.clips.begin(), manifest.clips.end(),
                                 [&](const tools::ClipManifestEntry& e) { return e.path == o.input_clip; });
  if (clip == manifest.clips.end()) throw std::runtime_error("the manifest has no clip " + o.input_clip);
  const sim::SimulationSource source =
      sim::load_simulation_source(clip->file, clip->metres_per_unit(), clip->true_fps, clip->frame0_is_tpose);

  if (o.verbose) {
    // Scheduling shapes the tail: say what this run had (docs/results.md, "Frame time").
    sched_param param{};
    const int policy = sched_getscheduler(0);
    (void)sched_getparam(0, &param);
    cpu_set_t cpus;
    CPU_ZERO(&cpus);
    const int cpu_count = sched_getaffinity(0, sizeof cpus, &cpus) == 0 ? CPU_COUNT(&cpus) : -1;
    std::printf("bench: scheduling %s priority %d, %d CPU(s) allowed\n",
                policy == SCHED_FIFO ? "SCHED_FIFO"
                : policy == SCHED_RR ? "SCHED_RR"
                                     : "SCHED_OTHER",
                param.sched_priority, cpu_count);
  }
  std::vector<std::string> blobs = o.blobs;
  if (blobs.empty()) {
    for (const std::uint32_t n : o.sizes) blobs.push_back(baked_database(o, manifest, n));
  }
  std::vector<StageRow> rows;
  for (const std::string& path : blobs) {
    platform::Database db;
    BlobErrorDetail error;
    if (failed(db.open(path.c_str(), {}, &error))) {
      std::array<char, 256> text{};
      (void)format_blob_error(error, text);
      throw std::runtime_error(path + ": " + text.data());
    }
    const BlobView& view = db.view();
    sim::SimulationOptions sim_options;  // seed 1: the same performer and noise for every database
    const eval::EvalTake take = eval::simulated_take(view, source, o.rate_hz, sim_options, o.input_clip, "bench",
                                                     nullptr, eval::CalibrationProtocol::kMark);
    if (o.verbose) {
      std::printf("bench: %s: %u poses; input %s, %zu steps at %.0f Hz (%zu of the T-pose hold), %d frames measured\n",
                  path.c_str(), view.pose_count(), o.input_clip.c_str(), take.frames.size(), o.rate_hz,
                  take.first_scored, o.frames);
      std::fflush(stdout);
    }
    for (const ReconstructionMethod method : methods) {
      // IK only and krr use no neighbour set: one run, k = 0.
      const bool no_k = method == ReconstructionMethod::kIkOnly || method == ReconstructionMethod::kGlobalKernelRidge;
      const std::vector<int> ks = no_k ? std::vector<int>{0} : o.ks;
      for (const int k : ks) {
        ReconstructorConfig config;
        config.method = method;
        if (k > 0) config.k = k;
        if (o.knn_leaves >= 0) config.knn_max_leaves = static_cast<std::uint32_t>(o.knn_leaves);
        const RunTimes times = run_one(o, view, take, config);
        if (o.callgrind) continue;
        for (int s = 0; s < kStageCount; ++s) {
          const auto& v = times.us[static_cast<std::size_t>(s)];
          rows.push_back({kStages[s], method_name(method), view.pose_count(), k, percentile(v, 0.5),
                          percentile(v, 0.99), percentile(v, 1.0), -1});
        }
      }
    }
  }
  return rows;
}

void print_frame_bench(const std::vector<StageRow>& rows, std::FILE* out) {
  struct Run {
    std::string method;
    std::uint32_t db_poses;
    int k;
  };
  std::vector<Run> runs;
  std::vector<std::uint32_t> sizes;
  std::vector<std::pair<std::string, int>> configs;  // method, k in first-seen order
  for (const StageRow& r : rows) {
    if (r.stage != "frame") continue;
    runs.push_back({r.method, r.db_poses, r.k});
    if (std::find(sizes.begin(), sizes.end(), r.db_poses) == sizes.end()) sizes.push_back(r.db_poses);
    if (std::find(configs.begin(), configs.end(), std::pair{r.method, r.k}) == configs.end())
      configs.emplace_back(r.method, r.k);
  }
  const auto find = [&](const std::string& stage, const std::string& method, std::uint32_t n,
                        int k) -> const StageRow* {
    for (const StageRow& r : rows) {
      if (r.stage == stage && r.method == method && r.db_poses == n && r.k == k) return &r;
    }
    return nullptr;
  };
  std::fprintf(out, "\nper-stage time, microseconds: p50 / p99 / max\n");
  std::fprintf(out, "%9s %-11s %3s", "db poses", "method", "k");
  for (const char* s : kStages) std::fprintf(out, " %22s", s);
  std::fprintf(out, "\n");
  for (const Run& run : runs) {
    std::fprintf(out, "%9u %-11s %3d", run.db_poses, run.method.c_str(), run.k);
    for (const char* s : kStages) {
      const StageRow* r = find(s, run.method, run.db_poses, run.k);
      char cell[64];
      std::snprintf(cell, sizeof cell, "%.1f / %.1f / %.0f", r->p50_us, r->p99_us, r->max_us);
      std::fprintf(out, " %22s", cell);
    }
    std::fprintf(out, "\n");
  }
  std::fprintf(out,
               "\nwhole frame beside the references: seed paper 12,500 us a frame (80 fps, 2013 Core i7, <= 47k "
               "poses); IS-900 update period %.0f us (180 Hz)\n",
               kIs900PeriodUs);
  std::fprintf(out, "%-11s %3s", "method", "k");
  for (const std::uint32_t n : sizes) std::fprintf(out, "  %9u p50 / p99 us", n);
  std::fprintf(out, "   p99 growth   largest db: p99 vs paper, vs IS-900 period\n");
  for (const auto& [method, k] : configs) {
    std::fprintf(out, "%-11s %3d", method.c_str(), k);
    const StageRow* smallest = nullptr;
    const StageRow* largest = nullptr;
    for (const std::uint32_t n : sizes) {
      const StageRow* r = find("frame", method, n, k);
      if (r == nullptr) {
        std::fprintf(out, "  %22s", "-");
        continue;
      }
      if (smallest == nullptr) smallest = r;
      largest = r;
      char cell[64];
      std::snprintf(cell, sizeof cell, "%.1f / %.1f", r->p50_us, r->p99_us);
      std::fprintf(out, "  %22s", cell);
    }
    if (largest != nullptr) {
      std::fprintf(out, "   x%-10.2f   %.1fx faster, %.2f of the period\n", largest->p99_us / smallest->p99_us,
                   kSeedPaperFrameUs / largest->p99_us, largest->p99_us / kIs900PeriodUs);
    } else {
      std::fprintf(out, "\n");
    }
  }
  std::fflush(out);
}

std::string stage_rows_to_json(const std::vector<StageRow>& rows) {
  std::vector<tools::JsonRow> out;
  out.reserve(rows.size());
  for (const StageRow& r : rows) {
    tools::JsonRow row;
    row["stage"] = r.stage;
    row["method"] = r.method;
    row["db_poses"] = r.db_poses;
    row["k"] = r.k;
    tools::add_latency_us(row, r.p50_us, r.p99_us, r.max_us);
    row["instructions"] = tools::json_measured(r.instructions);  // null: no perf counters
    out.push_back(std::move(row));
  }
  return tools::json_rows_text(out);
}

}  // namespace sparsecap::bench
