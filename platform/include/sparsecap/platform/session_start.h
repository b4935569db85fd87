// The start-up `sparsecap run` (the live daemon) and `sparsecap replay` share: the database
// opened and verified, the T-pose detector sized from it, the reconstructor configured and
// started. Start-up only: these allocate (strings, the alternative poses) and never throw
// (the platform library is built without exceptions); the frame loop then runs on what they
// sized. Each returns "" on success or one sentence saying why not, for the caller to prefix.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sparsecap/core/reconstructor.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/platform/database.h"

namespace sparsecap::platform {

/// Maps and verifies the blob at path into *db: "" or the I/O error or the verifier's finding.
std::string open_database(const std::string& path, Database* db);

/// The detector options of a T-pose held on a surveyed mark: mark = YAW_DEG,X,Y,Z[,SCALE]
/// (checked by the caller: 4 or 5 values); empty = the free protocol (default options).
TPoseDetectorOptions detector_options_for_mark(const std::vector<float>& mark);

/// What the detector points at (so it lives as long as the detector): the database's skeleton,
/// sensor set, calibration T-pose and alternative calibration poses.
struct CalibrationStart {
  Skeleton skeleton;
  SensorSet set;
  Pose tpose;
  std::vector<Pose> alternatives;
  std::unique_ptr<TPoseDetector> detector = std::make_unique<TPoseDetector>();
};

/// Loads the skeleton, set and calibration poses of blob into *out and initialises its
/// detector with options. Fails for a blob without them or one the detector rejects.
std::string start_calibration(const BlobView& blob, const TPoseDetectorOptions& options, CalibrationStart* out);

/// The reconstruction choices of the command line or run.toml.
struct ReconstructionChoice {
  /// "auto" (the product pipeline, product_config: krr on a blob with the global model, else
  /// kcca) or a method name of parse_method.
  std::string method = "auto";
  int k = 8;
  bool temporal_filter = true;
  bool ik = true;
  /// Bit i: sensor i of the set is worn (ReconstructorConfig::enabled_sensors).
  std::uint32_t enabled_sensors = ReconstructorConfig{}.enabled_sensors;
};

/// The reconstructor configuration of choice on blob (product_config, then the choices; the
/// input filter stays the product's, for the caller to decide), or false with *why for an
/// unknown method.
bool reconstructor_config(const BlobView& blob, const ReconstructionChoice& choice, ReconstructorConfig* out,
                          std::string* why);

/// Starts *reconstructor on blob with config: "" or why not (krr without the global model).
std::string start_reconstructor(const BlobView& blob, const ReconstructorConfig& config, Reconstructor* reconstructor);

}  // namespace sparsecap::platform
