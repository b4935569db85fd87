// sparsecap-tool bake: BVH or ASF/AMC clips (files or a clips.tsv manifest) into a motion database blob.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/tools/asf_amc.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::cli {
namespace {

struct BakeArgs {
  std::string output;
  std::string preset;
  std::vector<std::string> sensors;
  std::vector<float> weights;
  double rate_hz = 60.0;
  std::vector<double> speeds{1.0};
  bool mirror = false;
  std::size_t max_poses = 0;
  std::string manifest;
  std::vector<std::string> includes, excludes;
  std::vector<std::string> files;
  bool files_tpose = false;
  std::string units;
  double fps = 0.0;
  std::string skeleton, joint_map, tpose_from;
  int pca_dimension = 0;
  int leaf_size = 16;
  int global_features = 2000;
  float global_bandwidth_factor = 1.5f;
  std::vector<float> global_ridges{1e-5f, 1e-4f, 1e-3f, 1e-2f};
  std::uint64_t global_seed = 1;
  bool quiet = false;
};

int run_bake(const BakeArgs& a) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  std::vector<bake::BakeSource> sources;
  if (!a.manifest.empty()) {
    const tools::ClipManifestResult m = tools::read_clip_manifest(a.manifest);
    if (!m.ok()) {
      std::fprintf(stderr, "sparsecap-tool bake: %s\n", m.error->format(a.manifest).c_str());
      return 1;
    }
    sources = bake::select_sources(m.manifest, a.includes, a.excludes);
  } else {
    std::optional<float> units;
    if (!a.units.empty()) {
      units = tools::parse_metres_per_unit(a.units);
      if (!units) {
        std::fprintf(stderr, "sparsecap-tool bake: --units '%s' is not m, cm, mm, in, cmu or a number\n",
                     a.units.c_str());
        return 1;
      }
    }
    std::string asf;  // an ASF file names the skeleton of the AMC files after it
    for (const std::string& f : a.files) {
      if (tools::is_asf_path(f)) {
        asf = f;
        continue;
      }
      sources.push_back({f, f, a.fps, a.files_tpose, units ? *units : tools::guess_metres_per_unit(f), asf});
    }
    if (sources.empty()) {
      std::fprintf(stderr, "sparsecap-tool bake: no clip: an ASF file is a skeleton; give AMC files after it\n");
      return 1;
    }
  }
  bake::BakeOptions options;
  options.skeleton = a.skeleton;
  options.joint_map = a.joint_map;
  options.tpose_from = a.tpose_from;
  options.preset = a.preset;
  options.sensors = a.sensors;
  if (!a.weights.empty()) {
    if (a.weights.size() != kFeatureTermCount) {
      std::fprintf(stderr, "sparsecap-tool bake: --weights takes 6 numbers (c_p c_q c_v c_w c_d c_e)\n");
      return 1;
    }
    for (std::size_t i = 0; i < a.weights.size(); ++i) options.weights.c[i] = a.weights[i];
  }
  options.rate_hz = a.rate_hz;
  options.speeds = a.speeds;
  options.mirror = a.mirror;
  options.max_poses = a.max_poses;
  options.build.pca_dimension = a.pca_dimension;
  options.build.leaf_size = a.leaf_size;
  options.fit_global_model = a.global_features > 0;
  options.global_model.feature_count = a.global_features;
  options.global_model.bandwidth_factor = a.global_bandwidth_factor;
  options.global_model.ridge_candidates = a.global_ridges;
  options.global_model.seed = a.global_seed;
  const bool tty = isatty(STDERR_FILENO) != 0;
  if (!a.quiet) {
    options.global_model.progress = [tty, start](const char* stage, double fraction) {
      const double s = std::chrono::duration<double>(Clock::now() - start).count();
      if (tty) {
        std::fprintf(stderr, "\rbake: global model: %s %3.0f%%, %.1f s   ", stage, 100.0 * fraction, s);
        if (fraction >= 1.0) std::fprintf(stderr, "\n");
      } else if (fraction >= 1.0) {
        std::fprintf(stderr, "bake: global model: %s done, %.1f s\n", stage, s);
      }
    };
    options.progress = [tty, start](std::size_t done, std::size_t total, std::size_t poses) {
      const double s = std::chrono::duration<double>(Clock::now() - start).count();
      if (tty) {
        std::fprintf(stderr, "\rbake: read %zu/%zu clips, %zu poses, %.1f s", done, total, poses, s);
        if (done == total) std::fprintf(stderr, "\n");
      } else if (done == total || done % 10 == 0) {
        std::fprintf(stderr, "bake: read %zu/%zu clips, %zu poses, %.1f s\n", done, total, poses, s);
      }
    };
  }
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(sources, options, &report);
  tools::write_blob_file(a.output, bytes);
  const double total_s = std::chrono::duration<double>(Clock::now() - start).count();
  for (const std::string& warning : report.warnings) std::fprintf(stderr, "bake: warning: %s\n", warning.c_str());
  if (!a.quiet) {
    for (const bake::BakeClipReport& c : report.clips) {
      if (c.dropped_head_frames > 0) {
        std::fprintf(stderr, "bake: %s: dropped %d frames with the head turned beyond 120 degrees\n", c.name.c_str(),
                     c.dropped_head_frames);
      }
    }
  }
  std::printf("baked %s: %zu clips, %zu poses, %d corrupt frames dropped, %d distinct calibration T-poses kept\n",
              a.output.c_str(), report.clips.size(), report.poses, report.dropped_head_frames,
              report.calibration_poses);
  std::printf("  skeleton: %s; calibration T-pose: %s\n", report.canonical_skeleton.c_str(),
              report.have_calibration_pose ? bake::to_string(report.calibration_source) : "none");
  {
    int retargeted = 0;
    float low = 1.0f, high = 1.0f, spread = 0.0f, spread_scaled = 0.0f;
    for (const bake::BakeClipReport& c : report.clips) {
      if (!c.retargeted) continue;
      ++retargeted;
      low = std::min(low, c.scale);
      high = std::max(high, c.scale);
      spread = std::max(spread, c.bone_spread);
      spread_scaled = std::max(spread_scaled, c.bone_spread_scaled);
      std::printf("  retargeted %s: scale %.4f, bones differ by up to %.1f %% (%.1f %% after scaling)%s%s\n",
                  c.name.c_str(), static_cast<double>(c.scale), 100.0 * c.bone_spread, 100.0 * c.bone_spread_scaled,
                  c.through_map ? ", through the joint map" : "",
                  c.folded_root_joints > 0
                      ? (", " + std::to_string(c.folded_root_joints) + " joint(s) above the root folded in").c_str()
                      : "");
    }
    std::printf(
        "  retargeting: %d of %zu clips, scales %.4f..%.4f, bone-length spread up to %.1f %% (%.1f %% after scaling)\n",
        retargeted, report.clips.size(), static_cast<double>(low), static_cast<double>(high), 100.0 * spread,
        100.0 * spread_scaled);
  }
  std::printf("  features D=%d, tree on d=%d PCA dims (%.1f%% variance), %u nodes, depth %u, %d animated joints\n",
              report.feature_dimension, report.build.pca_dimension, 100.0 * report.build.explained_variance,
              report.build.node_count, report.build.tree_depth, report.build.animated_joint_count);
  if (options.fit_global_model) {
    const blob::GlobalModelRecord& g = report.global_model;
    std::printf(
        "  global model: R=%d random features, sigma %.3f (%.2f x median distance), lambda %g chosen on %u held-out "
        "samples (joint rotation error %.2f deg; tried",
        a.global_features, static_cast<double>(g.bandwidth), static_cast<double>(g.bandwidth_factor),
        static_cast<double>(g.ridge), g.validation_count, static_cast<double>(g.validation_rotation_deg));
    for (std::uint32_t i = 0; i < g.candidate_count; ++i) {
      std::printf(" %g: %.2f", static_cast<double>(g.candidate_ridge[i]),
                  static_cast<double>(g.candidate_rotation_deg[i]));
    }
    std::printf("), fitted on %u samples in %.1f s\n", g.training_count, report.seconds_global_model);
  }
  std::printf(
      "  %llu bytes (%.0f bytes/pose); read %.2f s, features %.2f s, PCA %.2f s, tree %.2f s, write %.2f s, total %.2f "
      "s\n",
      static_cast<unsigned long long>(report.build.file_size), report.build.bytes_per_pose, report.seconds_read,
      report.seconds_features, report.build.seconds_pca, report.build.seconds_tree, report.build.seconds_write,
      total_s);
  return 0;
}

}  // namespace

void add_bake_command(CLI::App& app, int& exit_status) {
  auto args = std::make_shared<BakeArgs>();
  CLI::App* cmd = app.add_subcommand("bake", "Bake BVH or ASF/AMC clips into a motion database blob");
  cmd->add_option("-o,--output", args->output, "Blob file to write")->required();
  cmd->add_option("--preset", args->preset,
                  "Sensor preset: cmu-daz, cmu-iclone, cmu-hahne (default: the one that fits)");
  cmd->add_option("--sensors", args->sensors,
                  "Sensors, comma-separated: preset names (pelvis,lhand,rhand,lankle,rankle,head) or name=joint; "
                  "pelvis first (without pelvis the first sensor is the body's reference, e.g. rhand alone)")
      ->delimiter(',');
  cmd->add_option("--weights", args->weights, "Metric weights c_p,c_q,c_v,c_w,c_d,c_e (default 0.6,0.2,0.2,0,0,0)")
      ->delimiter(',');
  cmd->add_option("--rate", args->rate_hz, "Database rate in Hz (clips are resampled)")->check(CLI::PositiveNumber);
  cmd->add_option("--speeds", args->speeds, "Playback speeds to resample each clip at, comma-separated (augmentation)")
      ->delimiter(',');
  cmd->add_flag("--mirror", args->mirror, "Also add every clip mirrored left/right");
  cmd->add_option("--max-poses", args->max_poses, "Keep an even subsample of this many poses (0: all)");
  auto* manifest = cmd->add_option("--manifest", args->manifest, "A manifest in the clips.tsv format");
  cmd->add_option("--include", args->includes, "Glob on the manifest's path column; repeatable")->needs(manifest);
  cmd->add_option("--exclude", args->excludes, "Glob on the manifest's path column; repeatable")->needs(manifest);
  auto* files = cmd->add_option("files", args->files,
                                "BVH files, or AMC files each after its ASF skeleton (else SUBJECT.asf beside it) "
                                "(instead of --manifest)");
  files->excludes(manifest);
  cmd->add_flag("--tpose", args->files_tpose, "BVH files: frame 0 is a T-pose (calibration reference)")->needs(files);
  cmd->add_option("--fps", args->fps, "BVH files: true frame rate, overriding the headers")->needs(files);
  cmd->add_option("--units", args->units, "BVH files: m, cm, mm, in, cmu or metres per unit (default: guessed)")
      ->needs(files);
  cmd->add_option("--skeleton", args->skeleton,
                  "Canonical skeleton every clip is retargeted onto: FILE.bvh, or mean (default: the first clip's)");
  cmd->add_option("--joint-map", args->joint_map,
                  "How joints of another hierarchy correspond: a joint map file (JOINT BONE lines) or builtin");
  cmd->add_option("--tpose-from", args->tpose_from,
                  "Calibration T-pose FILE.bvh:FRAME (default: the clips' frame-0 T-poses, else the rest pose when it "
                  "is a T-pose, else a synthesised one)");
  cmd->add_option("--pca-dim", args->pca_dimension, "Dimensions the kd-tree splits on (0: by explained variance)");
  cmd->add_option("--leaf-size", args->leaf_size, "Most points per kd-tree leaf")->check(CLI::Range(1, 256));
  cmd->add_option("--global-features", args->global_features,
                  "Random Fourier features of the global pose model (0: no model; format 1.0/1.1 blob)")
      ->check(CLI::Range(0, static_cast<int>(blob::kMaxGlobalFeatures)));
  cmd->add_option("--global-bandwidth", args->global_bandwidth_factor,
                  "Global model kernel width over the median pairwise feature distance")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--global-ridge", args->global_ridges,
                  "Regulariser candidates (per sample) the held-out clips choose from, comma-separated")
      ->delimiter(',');
  cmd->add_option("--global-seed", args->global_seed, "Seed of the global model's random features");
  cmd->add_flag("-q,--quiet", args->quiet, "No progress output");
  cmd->callback([args, &exit_status] {
    if (args->manifest.empty() && args->files.empty()) {
      throw CLI::ValidationError("bake", "give --manifest clips.tsv or BVH files");
    }
    exit_status = run_reporting_errors("bake", [&] { return run_bake(*args); });
  });
}

}  // namespace sparsecap::cli
