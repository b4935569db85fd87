#include "sparsecap/platform/session_start.h"

#include <algorithm>
#include <array>

namespace sparsecap::platform {

std::string open_database(const std::string& path, Database* db) {
  BlobErrorDetail error;
  const Result r = db->open(path.c_str(), {}, &error);
  if (!failed(r)) return "";
  if (r == Result::io_error) return db->io_error_message();
  std::array<char, 256> text{};
  (void)format_blob_error(error, text);
  return text.data();
}

TPoseDetectorOptions detector_options_for_mark(const std::vector<float>& mark) {
  TPoseDetectorOptions options;
  if (mark.size() < 4) return options;
  options.use_mark = true;
  options.mark.facing_yaw_rad = degrees_to_radians(mark[0]);
  options.mark.translation = Vec3(mark[1], mark[2], mark[3]);
  options.mark.scale = mark.size() == 5 ? mark[4] : 0.0f;
  options.calibration.center_tpose_horizontally = true;
  return options;
}

std::string start_calibration(const BlobView& blob, const TPoseDetectorOptions& options, CalibrationStart* out) {
  if (blob.load_skeleton(&out->skeleton) != Result::ok || blob.load_sensor_set(&out->set) != Result::ok) {
    return "the database has no usable skeleton or sensor set";
  }
  if (blob.load_calibration_pose(&out->tpose) != Result::ok) {
    return "the database has no calibration T-pose (bake it from clips whose frame 0 is a T-pose)";
  }
  if (out->detector->init(&out->skeleton, &out->tpose, &out->set, options) != Result::ok) {
    return "the T-pose detector rejected the database";
  }
  out->alternatives.resize(static_cast<std::size_t>(std::max(0, blob.calibration_pose_count() - 1)));
  for (std::size_t i = 0; i < out->alternatives.size(); ++i) {
    if (blob.load_calibration_pose(static_cast<int>(i) + 1, &out->alternatives[i]) != Result::ok) {
      return "the database has an unreadable calibration pose";
    }
  }
  if (out->detector->set_alternative_poses(out->alternatives) != Result::ok) {
    return "the T-pose detector rejected a calibration pose";
  }
  return "";
}

bool reconstructor_config(const BlobView& blob, const ReconstructionChoice& choice, ReconstructorConfig* out,
                          std::string* why) {
  *out = product_config(blob);
  if (choice.method != "auto" && !parse_method(choice.method.c_str(), &out->method)) {
    *why = "unknown method '" + choice.method + "' (auto, ik, nn, blend, linear, kcca, kcca-global, krr)";
    return false;
  }
  out->k = choice.k;
  out->temporal_filter = choice.temporal_filter;
  out->ik = choice.ik;
  out->enabled_sensors = choice.enabled_sensors;
  return true;
}

std::string start_reconstructor(const BlobView& blob, const ReconstructorConfig& config, Reconstructor* reconstructor) {
  const Result r = reconstructor->init(blob, config);
  if (r == Result::ok) return "";
  return r == Result::not_found ? "method krr needs a database baked with the global pose model"
                                : "the reconstruction cannot start with this database and configuration";
}

}  // namespace sparsecap::platform
