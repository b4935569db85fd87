#include "sparsecap/core/global_pose_model.h"

#include <Eigen/Core>

#include "sparsecap/core/sensor_features.h"

namespace sparsecap {

Result GlobalPoseModelJob::run() const {
  if (model == nullptr || model->record == nullptr || scratch == nullptr || pose == nullptr)
    return Result::invalid_argument;
  const blob::GlobalModelRecord& g = *model->record;
  const auto r = static_cast<Eigen::Index>(g.feature_count);
  const auto outputs = static_cast<Eigen::Index>(g.output_dimension);
  const auto stride = static_cast<Eigen::Index>(blob::round_up(g.input_dimension, blob::kFeatureStrideMultiple));
  if (static_cast<Eigen::Index>(standardised.size()) < stride || model->joints.empty() ||
      model->joints.back().joint >= pose->joint_count) {
    return Result::invalid_argument;
  }
  using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::Map<const RowMajor> frequencies(model->projection, r, stride);
  const Eigen::Map<const Eigen::VectorXf> phases(model->phases, r);
  const Eigen::Map<const RowMajor> coefficients(model->coefficients, r + 1, outputs);
  const Eigen::Map<const Eigen::VectorXf> x(standardised.data(), stride);
  Eigen::Map<Eigen::VectorXf> z(scratch->features.data(), r);
  Eigen::Map<Eigen::VectorXf> y(scratch->outputs.data(), outputs);
  z.noalias() = frequencies * x;
  z = (z + phases).array().cos().matrix();
  y.noalias() = coefficients.topRows(r).transpose() * z;
  y += coefficients.row(r).transpose();
  for (std::size_t i = 0; i < model->joints.size(); ++i) {
    const blob::GlobalModelJointRecord& joint = model->joints[i];
    const Quat mean(joint.rotation[0], joint.rotation[1], joint.rotation[2], joint.rotation[3]);
    const Vec3 v = y.segment<3>(static_cast<Eigen::Index>(3 * i));
    pose->local_rotations[static_cast<std::size_t>(joint.joint)] = (mean * rotation_exp(v)).normalized();
  }
  return Result::ok;
}

}  // namespace sparsecap
