#include "sparsecap/eval/evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "sparsecap/eval/sensor_setup.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::eval {

namespace {

double percentile(std::vector<float> values, double q) {
  if (values.empty()) return 0.0;
  const auto i = static_cast<std::size_t>(
      std::min<double>(static_cast<double>(values.size() - 1), std::floor(q * static_cast<double>(values.size()))));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(i), values.end());
  return values[i];
}

std::string safe_file_name(std::string name) {
  for (char& c : name) {
    if (c == '/' || c == ' ' || c == '#') c = '_';
  }
  return name;
}

}  // namespace

std::vector<EvalRow> run_evaluation(const BlobView& blob, const std::vector<EvalTake>& takes,
                                    const EvalRunOptions& options) {
  Skeleton skeleton;
  SensorSet set;
  if (blob.load_skeleton(&skeleton) != Result::ok || blob.load_sensor_set(&set) != Result::ok) return {};
  std::vector<JointIndex> sensor_joints;
  for (int i = 0; i < set.count; ++i) sensor_joints.push_back(set.sensors[static_cast<std::size_t>(i)].joint);
  std::vector<EvalRow> rows;
  for (int count : options.sensor_counts) {
    const SensorSetup setup = sensor_setup(set, count);
    if (setup.mask == 0) {
      std::fprintf(stderr,
                   "eval: no %d-sensor setup with this blob's sensors (1: the right hand alone, a blob baked "
                   "with --sensors rhand; 2: pelvis + rhand; 3: + lhand; 4: + head; 5, 6: the blob's first ones)\n",
                   count);
      continue;
    }
    std::vector<JointIndex> live_joints;
    for (int i = 0; i < set.count; ++i) {
      if ((setup.mask & (1u << i)) != 0) live_joints.push_back(sensor_joints[static_cast<std::size_t>(i)]);
    }
    const MetricJoints joints = default_metric_joints(skeleton, live_joints);
    for (ReconstructionMethod method : options.methods) {
      ReconstructorConfig config = options.base;
      config.method = method;
      config.enabled_sensors = setup.mask;
      Reconstructor reconstructor;
      if (const Result r = reconstructor.init(blob, config); r != Result::ok) {
        std::fprintf(stderr, "eval: method %s with %d sensors cannot start on this blob: %s\n", method_name(method),
                     count, describe(r));
        continue;
      }
      std::map<std::string, std::pair<MetricAccumulator, std::vector<float>>> per_set;
      for (const EvalTake& take : takes) {
        reconstructor.reset();
        std::vector<FrameJoints> predicted, truth;
        std::vector<Pose> poses;
        std::vector<float> times;
        ReconstructedFrame out;
        for (std::size_t f = 0; f < take.frames.size(); ++f) {
          if (reconstructor.step(take.frames[f], &out) != Result::ok) continue;
          poses.push_back(out.pose);
          if (f < take.first_scored) continue;
          predicted.push_back(frame_joints(skeleton, out.pose));
          truth.push_back(take.truth[f]);
          times.push_back(out.times.total_us);
        }
        MetricAccumulator acc;
        acc.add_take(predicted, truth, joints, take.rate_hz);
        EvalRow row{method_name(method),
                    count,
                    take.set_name,
                    take.name,
                    acc.result(),
                    percentile(times, 0.5),
                    percentile(times, 0.99),
                    {},
                    {},
                    {},
                    0.0};
        for (std::size_t f = 0; f < predicted.size(); ++f) {
          MetricAccumulator one;
          one.add_take({predicted[f]}, {truth[f]}, joints, take.rate_hz);
          row.frame_error_cm.push_back(static_cast<float>(one.result().mpjpe_cm));
          if (options.keep_positions) {
            row.frame_positions.push_back(predicted[f].world_positions);
            row.frame_truth.push_back(truth[f].world_positions);
          }
        }
        row.rate_hz = take.rate_hz;
        rows.push_back(row);
        auto& pooled = per_set[take.set_name];
        pooled.first.merge(acc);
        pooled.second.insert(pooled.second.end(), times.begin(), times.end());
        if (!options.out_dir.empty()) {
          tools::BvhClip clip;
          const auto layout = tools::default_bvh_channel_layout(skeleton);
          if (tools::bvh_from_poses(skeleton, layout, 0.01f, 1.0 / take.rate_hz, poses, clip) == Result::ok) {
            std::filesystem::create_directories(options.out_dir);
            (void)tools::write_bvh_file(
                std::filesystem::path(options.out_dir) /
                    (safe_file_name(take.name) + "." + method_name(method) + "." + std::to_string(count) + ".bvh"),
                clip);
          }
        }
      }
      for (auto& [set_name, pooled] : per_set) {
        rows.push_back({method_name(method),
                        count,
                        set_name,
                        "all",
                        pooled.first.result(),
                        percentile(pooled.second, 0.5),
                        percentile(pooled.second, 0.99),
                        {},
                        {},
                        {},
                        0.0});
      }
    }
  }
  return rows;
}

}  // namespace sparsecap::eval
