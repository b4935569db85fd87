# core: the runtime library. Depends on Eigen and xxHash (header-only) only; no heap allocation after initialisation,
# no exceptions. Never depends on tools/.
sparsecap_add_library(sparsecap_core ALIAS sparsecap::core NO_EXCEPTIONS
  SOURCES
    src/result.cpp
    src/math.cpp
    src/skeleton.cpp
    src/pose.cpp
    src/forward_kinematics.cpp
    src/sensor_set.cpp
    src/sensor_features.cpp
    src/sensor_filter.cpp
    src/sample_gate.cpp
    src/reconstructor.cpp
    src/blob_hash.cpp
    src/blob_verify.cpp
    src/blob_view.cpp
    src/knn.cpp
    src/local_regression.cpp
    src/global_pose_model.cpp
    src/two_bone_ik.cpp
    src/temporal_filter.cpp
    src/calibration.cpp
    src/tpose_detector.cpp
  PUBLIC Eigen3::Eigen
  PRIVATE sparsecap_xxhash)
# The kNN query computes the same numbers on every target (no fused multiply-adds).
set_source_files_properties(src/knn.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
