// sparsecap-tool eval: the accuracy benchmark of shared/docs/evaluation.md on any baked blob.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <fnmatch.h>

#include "commands.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/bake/retarget.h"
#include "sparsecap/eval/evaluate.h"
#include "sparsecap/eval/html_report.h"
#include "sparsecap/eval/recordings.h"
#include "sparsecap/eval/report.h"
#include "sparsecap/eval/simulated_take.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/sim/recording.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/clip_manifest.h"

namespace sparsecap::cli {
namespace {

struct EvalArgs {
  std::string db;
  std::string manifest;
  std::string recordings;
  std::vector<std::string> files, includes, excludes, sets;
  std::vector<std::string> methods{"ik", "nn", "blend", "linear", "kcca", "kcca-global", "krr"};
  std::vector<int> sensors{5, 3};
  std::uint64_t seed = 1;
  std::string json, out_dir, sensors_out, report_dir;
  double rate_hz = 60.0;
  float body_scale = 1.0f;
  double dropouts_per_minute = 0.0;
  bool no_offsets = false, no_noise = false, no_filter = false, no_ik = false;
  bool arms_down = false;
  float arms_down_wobble_deg = 0.0f;
  // The realistic performer (sim::SimulationOptions); negative noise: the simulator's default.
  float position_noise_mm = -1.0f, rotation_noise_deg = -1.0f;
  bool noise_per_axis = false;
  float sway_mm = 0.0f, tremor_mm = 0.0f, own_tpose_deg = 0.0f;
  // The calibration's prior on the performer's own T-pose (CalibrationOptions), degrees; < 0: default.
  float own_tpose_prior_deg = -1.0f;
  int k = 8;
  std::string calibration = "mark";
  std::string joint_map;
  bool input_filter = false;
  std::vector<float> input_filter_process;
  std::string input_filter_kind = "kalman";
  std::vector<float> one_euro;
  float far_start = 0.0f, far_end = 0.0f;
  float torso_align_prior = ReconstructorConfig{}.torso_align_prior;
  float torso_reach_prior = ReconstructorConfig{}.torso_reach_prior;
  float torso_max_turn_deg = ReconstructorConfig{}.torso_max_turn_deg;
  std::uint32_t knn_leaves = ReconstructorConfig{}.knn_max_leaves;
  bool per_joint = false;
  float arm_swivel_weight = ReconstructorConfig{}.arm_swivel_weight,
        leg_swivel_weight = ReconstructorConfig{}.leg_swivel_weight;
  std::string leg_swivel = "sensor", arm_swivel = "sensor";
  // The local model's and the eq. 6 filter's parameters (defaults: the paper's).
  LocalRegressionConfig regression{};
  std::string kcca_width_rule = "std";
  std::vector<float> kcca_width_scale;
  TemporalFilterOptions filter{};
};

struct TestClip {
  std::string name, set;
  std::filesystem::path file;
  double fps = 0.0;
  bool tpose = false;
  float metres_per_unit = 0.01f;
};

bool matches(const std::string& path, const std::string& globs) {
  std::size_t start = 0;
  while (start <= globs.size()) {
    const std::size_t end = std::min(globs.find(',', start), globs.size());
    const std::string glob = globs.substr(start, end - start);
    if (!glob.empty() && fnmatch(glob.c_str(), path.c_str(), 0) == 0) return true;
    start = end + 1;
  }
  return false;
}

/// The test clip as the blob's skeleton plays it when its hierarchy differs (joints folded above
/// the root, or another family through the joint map; bake/retarget.h); unchanged when it has
/// the blob's hierarchy (its own bone lengths are then the performer's).
sim::SimulationSource fit_to_blob(const BlobView& blob, sim::SimulationSource source, const std::string& name,
                                  const std::string& joint_map) {
  Skeleton skeleton;
  if (blob.load_skeleton(&skeleton) != Result::ok) return source;
  const std::string difference = bake::hierarchy_difference(skeleton, source.skeleton);
  if (difference.empty() && source.skeleton.joint_count() == skeleton.joint_count()) return source;
  std::optional<bake::JointMap> canonical_map, clip_map;
  std::optional<Pose> canonical_tpose, clip_tpose;
  if (!difference.empty() && !joint_map.empty()) {
    canonical_map = joint_map == "builtin" ? bake::JointMap::builtin_for(skeleton) : bake::read_joint_map(joint_map);
    clip_map = joint_map == "builtin" ? bake::JointMap::builtin_for(source.skeleton) : *canonical_map;
    Pose database_tpose;
    canonical_tpose = blob.load_calibration_pose(&database_tpose) == Result::ok
                          ? database_tpose
                          : bake::skeleton_tpose(skeleton, bake::preset_limbs(skeleton));
    clip_tpose =
        source.tpose ? *source.tpose : bake::skeleton_tpose(source.skeleton, bake::preset_limbs(source.skeleton));
  }
  const bake::Retargeter retarget(skeleton, source.skeleton, canonical_map ? &*canonical_map : nullptr,
                                  clip_map ? &*clip_map : nullptr, canonical_tpose ? &*canonical_tpose : nullptr,
                                  clip_tpose ? &*clip_tpose : nullptr, bake::preset_limbs(skeleton).lfoot, name);
  for (Pose& p : source.motion) p = retarget.apply(p);
  if (source.tpose) source.tpose = retarget.apply(*source.tpose);
  source.skeleton = skeleton;
  std::printf("eval: %s: retargeted onto the database skeleton (scale %.4f%s)\n", name.c_str(),
              double{retarget.scale()}, retarget.through_map() ? ", through the joint map" : "");
  return source;
}

/// The per-joint table of rows over the blob's body joints (nothing when the blob has no
/// skeleton or sensor set).
void print_per_joint(const BlobView& blob, const std::vector<eval::EvalRow>& rows) {
  Skeleton skeleton;
  SensorSet set;
  if (blob.load_skeleton(&skeleton) != Result::ok || blob.load_sensor_set(&set) != Result::ok) return;
  std::vector<JointIndex> sensor_joints;
  for (int i = 0; i < set.count; ++i) sensor_joints.push_back(set.sensors[static_cast<std::size_t>(i)].joint);
  eval::print_per_joint_table(rows, skeleton, eval::default_metric_joints(skeleton, sensor_joints).body, stdout);
}

std::vector<TestClip> select_tests(const EvalArgs& a) {
  std::vector<TestClip> out;
  if (a.manifest.empty()) {
    for (const std::string& f : a.files) out.push_back({f, "test", f, 0.0, false, tools::guess_metres_per_unit(f)});
    return out;
  }
  const tools::ClipManifestResult m = tools::read_clip_manifest(a.manifest);
  if (!m.ok()) throw std::runtime_error(m.error->format(a.manifest));
  for (const tools::ClipManifestEntry& e : m.manifest.clips) {
    std::string set;
    for (const std::string& spec : a.sets) {
      const auto eq = spec.find('=');
      if (eq != std::string::npos && matches(e.path, spec.substr(eq + 1))) {
        set = spec.substr(0, eq);
        break;
      }
    }
    if (set.empty() && !a.includes.empty()) {
      bool included = false;
      for (const std::string& g : a.includes) included = included || matches(e.path, g);
      if (included) set = "test";
    }
    if (set.empty()) continue;
    bool excluded = false;
    for (const std::string& g : a.excludes) excluded = excluded || matches(e.path, g);
    if (excluded) continue;
    out.push_back({e.path, set, e.file, e.true_fps, e.frame0_is_tpose, e.metres_per_unit()});
  }
  if (out.empty()) throw std::runtime_error("no test clip matches --set/--include");
  return out;
}

int run_eval(const EvalArgs& a) {
  platform::Database db;
  BlobErrorDetail error;
  if (Result r = db.open(a.db.c_str(), {}, &error); failed(r)) {
    std::array<char, 256> text{};
    (void)format_blob_error(error, text);
    std::fprintf(stderr, "sparsecap-tool eval: %s: %s\n", a.db.c_str(),
                 r == Result::io_error ? db.io_error_message() : text.data());
    return 1;
  }
  eval::EvalRunOptions options;
  for (const std::string& m : a.methods) {
    ReconstructionMethod method{};
    if (!parse_method(m.c_str(), &method)) {
      std::fprintf(stderr, "sparsecap-tool eval: unknown method '%s' (ik, nn, blend, linear, kcca, kcca-global, krr)\n",
                   m.c_str());
      return 1;
    }
    if (method == ReconstructionMethod::kGlobalKernelRidge && !db.view().has_global_model()) {
      std::fprintf(
          stderr,
          "sparsecap-tool eval: %s has no global pose model (bake with --global-features): method krr skipped\n",
          a.db.c_str());
      continue;
    }
    options.methods.push_back(method);
  }
  options.sensor_counts = a.sensors;
  options.base.k = a.k;
  options.base.temporal_filter = !a.no_filter;
  options.base.ik = !a.no_ik;
  options.base.input_filter = a.input_filter;
  options.base.knn_max_leaves = a.knn_leaves;
  options.base.arm_swivel_weight = a.arm_swivel_weight;
  options.base.leg_swivel_weight = a.leg_swivel_weight;
  options.base.regression = a.regression;
  options.base.filter = a.filter;
  {
    const std::pair<const char*, KernelWidthRule> rules[] = {{"std", KernelWidthRule::kStandardDeviation},
                                                             {"mean", KernelWidthRule::kMeanDistance},
                                                             {"median", KernelWidthRule::kMedianDistance}};
    const auto* rule =
        std::find_if(std::begin(rules), std::end(rules), [&](const auto& r) { return a.kcca_width_rule == r.first; });
    if (rule == std::end(rules)) {
      std::fprintf(stderr, "sparsecap-tool eval: unknown kernel width rule '%s' (std, mean, median)\n",
                   a.kcca_width_rule.c_str());
      return 1;
    }
    options.base.regression.kcca_width_rule = rule->second;
    if (!a.kcca_width_scale.empty()) {
      if (a.kcca_width_scale.size() != 2) {
        std::fprintf(stderr, "sparsecap-tool eval: --kcca-width-scale takes INPUT,OUTPUT\n");
        return 1;
      }
      options.base.regression.kcca_input_width_scale = a.kcca_width_scale[0];
      options.base.regression.kcca_output_width_scale = a.kcca_width_scale[1];
    }
    if (!options.base.regression.validate()) {
      std::fprintf(stderr, "sparsecap-tool eval: a local model parameter is out of range\n");
      return 1;
    }
  }
  for (const auto& [text, out] :
       {std::pair{&a.leg_swivel, &options.base.leg_swivel}, std::pair{&a.arm_swivel, &options.base.arm_swivel}}) {
    if (*text == "pose") {
      *out = LimbSwivel::kKeepPose;
    } else if (*text == "sensor") {
      *out = LimbSwivel::kFromEndSensor;
    } else {
      std::fprintf(stderr, "sparsecap-tool eval: unknown swivel '%s' (pose, sensor)\n", text->c_str());
      return 1;
    }
  }
  if (a.input_filter_process.size() == 2) {
    options.base.input_filter_options.position_process = a.input_filter_process[0];
    options.base.input_filter_options.rotation_process = a.input_filter_process[1];
  } else if (!a.input_filter_process.empty()) {
    std::fprintf(stderr, "sparsecap-tool eval: --input-filter-process takes two numbers, POSITION,ROTATION\n");
    return 1;
  }
  if (a.input_filter_kind == sensor_filter_kind_name(SensorFilterKind::kOneEuro)) {
    options.base.input_filter_options.kind = SensorFilterKind::kOneEuro;
  } else if (a.input_filter_kind != sensor_filter_kind_name(SensorFilterKind::kKalman)) {
    std::fprintf(stderr, "sparsecap-tool eval: unknown --input-filter-kind '%s' (kalman, one-euro)\n",
                 a.input_filter_kind.c_str());
    return 1;
  }
  if (a.one_euro.size() == 4) {
    SensorFilterOptions& f = options.base.input_filter_options;
    f.position_min_cutoff_hz = a.one_euro[0];
    f.position_beta = a.one_euro[1];
    f.rotation_min_cutoff_hz = a.one_euro[2];
    f.rotation_beta = a.one_euro[3];
  } else if (!a.one_euro.empty()) {
    std::fprintf(
        stderr,
        "sparsecap-tool eval: --one-euro takes four numbers, POS_MIN_CUTOFF_HZ,POS_BETA,ROT_MIN_CUTOFF_HZ,ROT_BETA\n");
    return 1;
  }
  if (!options.base.input_filter_options.validate()) {
    std::fprintf(stderr, "sparsecap-tool eval: input filter parameters must be positive and finite\n");
    return 1;
  }
  options.base.far_start = a.far_start;
  options.base.far_end = a.far_end;
  options.base.torso_align_prior = a.torso_align_prior;
  options.base.torso_reach_prior = a.torso_reach_prior;
  options.base.torso_max_turn_deg = a.torso_max_turn_deg;
  options.out_dir = a.out_dir;
  options.keep_positions = !a.report_dir.empty();
  sim::SimulationOptions sim_options;
  sim_options.seed = a.seed;
  sim_options.body_scale = a.body_scale;
  sim_options.mounting_offsets = !a.no_offsets;
  if (a.position_noise_mm >= 0.0f) sim_options.position_noise_m = 1e-3f * a.position_noise_mm;
  if (a.rotation_noise_deg >= 0.0f) sim_options.rotation_noise_rad = degrees_to_radians(a.rotation_noise_deg);
  sim_options.noise_per_axis = a.noise_per_axis;
  sim_options.sway_m = 1e-3f * a.sway_mm;
  sim_options.tremor_m = 1e-3f * a.tremor_mm;
  sim_options.own_tpose_rad = degrees_to_radians(a.own_tpose_deg);
  if (a.no_noise) sim_options.position_noise_m = sim_options.rotation_noise_rad = 0.0f;
  sim_options.dropouts_per_minute = a.dropouts_per_minute;
  if (a.arms_down) sim_options.arms_down_hold_s = 1.0;
  sim_options.arms_down_wobble_rad = degrees_to_radians(a.arms_down_wobble_deg);
  eval::CalibrationProtocol protocol{};
  if (!eval::parse_calibration_protocol(a.calibration, &protocol)) {
    std::fprintf(stderr, "sparsecap-tool eval: unknown calibration '%s' (free, mark, mark-known-scale)\n",
                 a.calibration.c_str());
    return 1;
  }
  std::printf(
      "eval: seed %llu, body scale %.2f, offsets %s, noise %s, dropouts %.1f/min, rate %.0f Hz, k %d, calibration "
      "%s%s\n",
      static_cast<unsigned long long>(a.seed), a.body_scale, a.no_offsets ? "off" : "on", a.no_noise ? "off" : "on",
      a.dropouts_per_minute, a.rate_hz, a.k, eval::to_string(protocol), a.arms_down ? ", arms-down hold on" : "");
  if (a.sway_mm > 0.0f || a.tremor_mm > 0.0f || a.own_tpose_deg > 0.0f || a.noise_per_axis) {
    std::printf("eval: performer: position noise %.1f mm %s, sway %.1f mm, tremor %.1f mm, own T-pose %.1f deg\n",
                1e3 * double{sim_options.position_noise_m}, a.noise_per_axis ? "per axis" : "RMS", double{a.sway_mm},
                double{a.tremor_mm}, double{a.own_tpose_deg});
  }
  if (a.arms_down && a.arms_down_wobble_deg > 0.0f) {
    std::printf("eval: arms-down hold: collars and elbows wobble by up to %.1f deg\n", double{a.arms_down_wobble_deg});
  }
  if (a.input_filter) {
    const SensorFilterOptions& f = options.base.input_filter_options;
    if (f.kind == SensorFilterKind::kOneEuro) {
      std::printf("eval: input filter on: one-euro, position %g Hz + %g per m/s, rotation %g Hz + %g per rad/s\n",
                  double{f.position_min_cutoff_hz}, double{f.position_beta}, double{f.rotation_min_cutoff_hz},
                  double{f.rotation_beta});
    } else {
      std::printf("eval: input filter on: kalman, process noise %g m^2/s^3, %g rad^2/s^3\n", double{f.position_process},
                  double{f.rotation_process});
    }
  }
  if (a.far_end > a.far_start) {
    std::printf("eval: toward IK only between nearest squared feature distances %g and %g\n", double{a.far_start},
                double{a.far_end});
  }

  if (!a.recordings.empty()) {
    // The conformance recordings: the product's defaults (free protocol), scored in the room.
    const std::vector<eval::ConformanceRecording> recordings = eval::read_conformance_recordings(a.recordings);
    // Without --methods: the product's pipeline, as `sparsecap replay` runs it.
    eval::EvalRunOptions product = options;
    if (a.methods == EvalArgs{}.methods) {
      product.base = product_config(db.view());
      product.base.k = options.base.k;
      product.methods = {product.base.method};
      std::printf("eval: recordings: the product's pipeline (%s, input filter %s)\n", method_name(product.base.method),
                  product.base.input_filter ? "on" : "off");
    }
    std::vector<eval::RecordingResult> results;
    for (const eval::ConformanceRecording& r : recordings) {
      TPoseDetectorOptions detector;
      if (a.own_tpose_prior_deg >= 0.0f)
        detector.calibration.own_tpose_rms_rad = degrees_to_radians(a.own_tpose_prior_deg);
      results.push_back(eval::evaluate_recording(db.view(), r, product, detector));
      const eval::RecordingResult& last = results.back();
      if (last.calibrated) {
        std::printf(
            "eval: %s: calibrated at %.2f s, scale %.4f, %d shoulder pivots, offsets %.1f cm rms, aligned by %s (yaw "
            "%.2f deg)\n",
            last.name.c_str(), last.calibrated_at_s, double{last.scale}, last.arm_pivots, double{last.rms_offset_cm},
            last.aligned_by_path ? "the root path" : "the pelvis heading", last.align_yaw_deg);
      } else {
        std::printf("eval: %s: not calibrated: %s\n", last.name.c_str(), last.error.c_str());
      }
    }
    eval::print_recording_table(results, stdout);
    if (a.per_joint) {
      eval::print_end_effector_bias(results, stdout);
      std::vector<eval::EvalRow> rows;
      for (const eval::RecordingResult& r : results) {
        for (eval::EvalRow row : r.rows) {
          row.test = r.name;  // one aggregate row per recording
          row.clip = "all";
          rows.push_back(std::move(row));
        }
      }
      print_per_joint(db.view(), rows);
    }
    int calibrated = 0;
    for (const eval::RecordingResult& r : results) calibrated += r.calibrated ? 1 : 0;
    return calibrated == static_cast<int>(results.size()) ? 0 : 2;
  }

  std::vector<eval::EvalTake> takes;
  const std::vector<TestClip> tests = select_tests(a);
  for (std::size_t i = 0; i < tests.size(); ++i) {
    const TestClip& t = tests[i];
    const sim::SimulationSource source = fit_to_blob(
        db.view(), sim::load_simulation_source(t.file, t.metres_per_unit, t.fps, t.tpose), t.name, a.joint_map);
    sim::SimulationOptions clip_options = sim_options;
    clip_options.seed = sim_options.seed + i;  // one stream per clip, printed below
    sim::Recording recording;
    CalibrationOptions calibration;
    if (a.own_tpose_prior_deg >= 0.0f) calibration.own_tpose_rms_rad = degrees_to_radians(a.own_tpose_prior_deg);
    takes.push_back(eval::simulated_take(db.view(), source, a.rate_hz, clip_options, t.name, t.set, &recording,
                                         protocol, calibration));
    std::printf("eval: %-40s set %s, %zu steps, seed %llu\n", t.name.c_str(), t.set.c_str(), takes.back().frames.size(),
                static_cast<unsigned long long>(clip_options.seed));
    if (!a.sensors_out.empty()) {
      std::filesystem::path path = a.sensors_out;
      if (tests.size() > 1) {
        std::string stem = t.name;
        for (char& c : stem) c = (c == '/' ? '_' : c);
        path = path.parent_path() / (path.stem().string() + "-" + stem + path.extension().string());
      }
      if (const auto e = sim::write_recording_file(path, recording)) {
        std::fprintf(stderr, "sparsecap-tool eval: %s\n", e->format(path.string()).c_str());
        return 1;
      }
    }
  }
  const std::vector<eval::EvalRow> rows = eval::run_evaluation(db.view(), takes, options);
  if (rows.empty()) {
    std::fprintf(stderr, "sparsecap-tool eval: no requested method and sensor setup can run on %s (see above)\n",
                 a.db.c_str());
    return 1;
  }
  eval::print_table(rows, stdout);
  if (a.per_joint) print_per_joint(db.view(), rows);
  if (!a.json.empty()) {
    std::ofstream(a.json) << eval::rows_to_json(rows);
  }
  if (!a.report_dir.empty()) {
    std::filesystem::create_directories(a.report_dir);
    const std::filesystem::path page = std::filesystem::path(a.report_dir) / "report.html";
    Skeleton skeleton;
    if (db.view().load_skeleton(&skeleton) != Result::ok ||
        !(std::ofstream(page) << eval::html_report(rows, skeleton))) {
      std::fprintf(stderr, "sparsecap-tool eval: cannot write %s\n", page.string().c_str());
      return 1;
    }
    std::printf("eval: report %s\n", page.string().c_str());
  }
  if (!a.out_dir.empty()) {
    for (int count : a.sensors) {
      std::ofstream(std::filesystem::path(a.out_dir) / ("per_frame_error_" + std::to_string(count) + ".svg"))
          << eval::per_frame_error_svg(rows, count);
    }
  }
  return 0;
}

}  // namespace

void add_eval_command(CLI::App& app, int& exit_status) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* cmd = app.add_subcommand("eval", "Accuracy benchmark: simulated trackers on test clips, every method");
  cmd->add_option("--db", a->db, "Database blob")->required();
  auto* manifest = cmd->add_option("--test", a->manifest, "Test clips: a manifest in the clips.tsv format");
  cmd->add_option(
         "--recordings", a->recordings,
         "Conformance recordings: a recordings.tsv (shared/recordings/README.md); each is calibrated with the "
         "product's defaults (free protocol) and scored against its clip in the room frame; exit 2 when one does "
         "not calibrate")
      ->excludes(manifest);
  cmd->add_option("files", a->files, "Test clips: BVH files (instead of --test)")->excludes(manifest);
  cmd->add_option("--set", a->sets, "Named test set NAME=GLOB[,GLOB...] on the manifest's path column; repeatable")
      ->needs(manifest);
  cmd->add_option("--include", a->includes, "Glob of test clips (set 'test'); repeatable")->needs(manifest);
  cmd->add_option("--exclude", a->excludes, "Glob of clips to leave out; repeatable")->needs(manifest);
  cmd->add_option("--methods", a->methods,
                  "Methods: ik,nn,blend,linear,kcca,kcca-global,krr (krr needs a blob with the global model)")
      ->delimiter(',');
  cmd->add_option("--sensors", a->sensors,
                  "Sensor setups: 5 (pelvis, hands, ankles), 3 (pelvis, hands), 2 (pelvis, rhand), 4 (pelvis, hands, "
                  "head), 6 (the blob's first six), 1 (rhand alone: a blob baked with --sensors rhand)")
      ->delimiter(',');
  cmd->add_option("--seed", a->seed, "Seed of the sensor simulation (clip i uses seed + i)");
  cmd->add_option("--json", a->json, "Write the rows as JSON");
  cmd->add_option("--report", a->report_dir,
                  "Write DIR/report.html: one self-contained page of the tables, per-frame error plots and the poses "
                  "played side by side");
  cmd->add_option("--out-dir", a->out_dir, "Write reconstructed BVH per method and per-frame error plots (SVG)");
  cmd->add_option("--sensors-out", a->sensors_out, "Write the simulated recording(s) as CSV");
  cmd->add_option("--rate", a->rate_hz, "Rate the test clips are played at, Hz")->check(CLI::PositiveNumber);
  cmd->add_option("--body-scale", a->body_scale, "Performer size relative to the clip (0.9, 1.1)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--dropouts", a->dropouts_per_minute, "Sensor dropout bursts per minute");
  cmd->add_option("--k", a->k, "Neighbours per frame")->check(CLI::Range(1, 32));
  cmd->add_option("--calibration", a->calibration,
                  "How the simulated performer calibrates: free (nothing known), mark (T-pose on a surveyed floor "
                  "mark; body scale fitted; default), mark-known-scale (also a measured body scale)");
  cmd->add_option("--joint-map", a->joint_map,
                  "Test clips of another hierarchy than the blob's: a joint map file or builtin (bake --joint-map)");
  cmd->add_option("--knn-leaves", a->knn_leaves, "Approximate kNN: kd-tree leaves visited per query (0 = exact)")
      ->capture_default_str();
  cmd->add_option("--leg-swivel", a->leg_swivel,
                  "Knee placement by IK: sensor (from the foot's orientation; default) or pose (as predicted)");
  cmd->add_option("--arm-swivel", a->arm_swivel,
                  "Elbow placement by IK: sensor (from the hand's orientation; default) or pose");
  cmd->add_option("--arm-swivel-weight", a->arm_swivel_weight,
                  "With --arm-swivel sensor: share of the sensor's side, 0..1 (default: the method's own, 1; krr 0.5)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--leg-swivel-weight", a->leg_swivel_weight,
                  "With --leg-swivel sensor: share of the sensor's side, 0..1 (default: the method's own, 1; krr 0.5)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--kcca-bases", a->regression.kcca_bases, "Kernel CCA: canonical bases l (default 5)")
      ->check(CLI::Range(1, 64));
  cmd->add_option(
      "--kcca-width-rule", a->kcca_width_rule,
      "Kernel CCA: Gaussian width rule std (the paper's: RMS distance to the mean), mean or median pairwise distance");
  cmd->add_option("--kcca-width-scale", a->kcca_width_scale,
                  "Kernel CCA: multipliers INPUT,OUTPUT of the widths (default 1,1)")
      ->delimiter(',');
  cmd->add_option("--kcca-regularisation", a->regression.kcca_regularisation,
                  "Kernel CCA: kappa relative to the mean kernel eigenvalue (default 0.05)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--filter-alpha", a->filter.alpha, "Eq. 6 filter: pull toward the prediction, 0..1 (default 0.3)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--filter-beta", a->filter.beta,
                  "Eq. 6 filter: share of the last displacement continued, 0..1 (default 0.4)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("--per-joint", a->per_joint,
                "Also print each body joint's rotation and position error (with --recordings: and each end effector's "
                "error in its joint's frame)");
  cmd->add_flag("--input-filter", a->input_filter, "Kalman-filter each sensor before features and IK");
  cmd->add_option("--input-filter-process", a->input_filter_process,
                  "Input filter process noise POSITION,ROTATION (m^2/s^3, rad^2/s^3)")
      ->delimiter(',');
  cmd->add_option("--input-filter-kind", a->input_filter_kind, "Input filter: kalman (default) or one-euro");
  cmd->add_option("--one-euro", a->one_euro,
                  "One-Euro parameters POS_MIN_CUTOFF_HZ,POS_BETA,ROT_MIN_CUTOFF_HZ,ROT_BETA (default 4,40,4,5)")
      ->delimiter(',');
  cmd->add_option("--far-blend", a->far_start, "Blend toward IK only from this nearest squared feature distance...");
  cmd->add_option("--far-blend-end", a->far_end, "...reaching IK only at this one (above --far-blend; default off)");
  cmd->add_option("--torso-align-prior", a->torso_align_prior,
                  "Torso lean onto the hand sensors (not ik): prior toward no turn (default 2; negative: off)");
  cmd->add_option("--torso-reach-prior", a->torso_reach_prior,
                  "Torso lean toward hands beyond reach (not ik): prior toward no turn (default 0.02; negative: off)");
  cmd->add_option("--torso-max-turn", a->torso_max_turn_deg, "Torso lean: most turn per step, degrees (default 20)")
      ->check(CLI::Range(0.0f, 180.0f));
  cmd->add_flag("--arms-down", a->arms_down,
                "The performer first holds the arms down for 1 s, then the T-pose (a second calibration hold that "
                "measures the shoulders)");
  cmd->add_option("--arms-down-wobble", a->arms_down_wobble_deg,
                  "With --arms-down: the collars and elbows also turn by up to this many degrees in the arms-down hold "
                  "(a swing that is not quite rigid; default 0)")
      ->check(CLI::Range(0.0f, 45.0f));
  cmd->add_flag("--no-offsets", a->no_offsets, "Simulate trackers without mounting offsets");
  cmd->add_flag("--no-noise", a->no_noise, "Simulate trackers without noise");
  cmd->add_option("--position-noise", a->position_noise_mm,
                  "Position noise, mm RMS (per axis with --noise-per-axis); default 3")
      ->check(CLI::Range(0.0f, 100.0f));
  cmd->add_option("--rotation-noise", a->rotation_noise_deg, "Orientation noise, RMS angle in degrees; default 0.5")
      ->check(CLI::Range(0.0f, 30.0f));
  cmd->add_option("--own-tpose-prior", a->own_tpose_prior_deg,
                  "The calibration's prior RMS on the performer's own T-pose, degrees (0: hold the database's exactly)")
      ->check(CLI::Range(0.0f, 45.0f));
  cmd->add_flag("--noise-per-axis", a->noise_per_axis,
                "--position-noise is each axis's sigma (the conformance recordings' way)");
  cmd->add_option("--sway", a->sway_mm,
                  "Postural sway in the holds, mm at the pelvis (x2 at the hands, x0.2 at the ankles)")
      ->check(CLI::Range(0.0f, 100.0f));
  cmd->add_option("--tremor", a->tremor_mm, "Hand tremor in the holds, mm amplitude at 9 Hz")
      ->check(CLI::Range(0.0f, 50.0f));
  cmd->add_option("--own-tpose", a->own_tpose_deg,
                  "The performer's own T-pose: arms 0.5-1 x DEG low, elbows bent and hands turned as much")
      ->check(CLI::Range(0.0f, 45.0f));
  cmd->add_flag("--no-filter", a->no_filter, "Disable the temporal filter of eq. 6");
  cmd->add_flag("--no-ik", a->no_ik, "Disable the limb IK");
  cmd->callback([a, &exit_status] {
    if (a->manifest.empty() && a->files.empty() && a->recordings.empty())
      throw CLI::ValidationError("eval", "give --test MANIFEST, BVH files or --recordings TSV");
    exit_status = run_reporting_errors("eval", [&] { return run_eval(*a); });
  });
}

}  // namespace sparsecap::cli
