#include "sparsecap/bake/global_model_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>

#include "sparsecap/core/sensor_features.h"

namespace sparsecap::bake {
namespace {

using MatrixXfR = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

constexpr Eigen::Index kBlockRows = 2048;

// Which poses train and which validate: every `stride`-th pose of each clip, the validation clips
// apart.
struct SampleSplit {
  std::vector<std::uint32_t> training, validation;
};

SampleSplit split_samples(const tools::BlobContents& c, const GlobalModelFitOptions& o) {
  const std::size_t n = c.pose_count();
  int stride = std::max(1, o.training_stride);
  while (n / static_cast<std::size_t>(stride) > o.max_training_samples) ++stride;
  SampleSplit split;
  for (std::size_t ci = 0; ci < c.clips.size(); ++ci) {
    const tools::BlobClip& clip = c.clips[ci];
    const bool held_out = o.validation_every > 1 && ci % static_cast<std::size_t>(o.validation_every) ==
                                                        static_cast<std::size_t>(o.validation_every - 1);
    std::vector<std::uint32_t>& into = held_out ? split.validation : split.training;
    for (std::uint32_t p = 0; p < clip.pose_count; p += static_cast<std::uint32_t>(stride))
      into.push_back(clip.first_pose + p);
  }
  if (split.validation.size() > o.max_validation_samples) {
    std::vector<std::uint32_t> kept;
    const std::size_t m = split.validation.size();
    for (std::size_t i = 0; i < o.max_validation_samples; ++i)
      kept.push_back(split.validation[i * m / o.max_validation_samples]);
    split.validation = std::move(kept);
  }
  if (split.training.empty()) {  // everything held out (a one-clip database with validation_every 1)
    split.training = std::move(split.validation);
    split.validation.clear();
  }
  return split;
}

// Running sums of the normal equations over a set of samples.
struct NormalEquations {
  Eigen::MatrixXd zz;  // Z^T Z, lower triangle
  Eigen::MatrixXd zy;  // Z^T Y
  Eigen::VectorXd z_sum;
  Eigen::VectorXd y_sum;
  double count = 0.0;

  NormalEquations(Eigen::Index r, Eigen::Index outputs)
      : zz(Eigen::MatrixXd::Zero(r, r)),
        zy(Eigen::MatrixXd::Zero(r, outputs)),
        z_sum(Eigen::VectorXd::Zero(r)),
        y_sum(Eigen::VectorXd::Zero(outputs)) {}

  void add(const MatrixXfR& z, const MatrixXfR& y) {
    Eigen::MatrixXf block = Eigen::MatrixXf::Zero(z.cols(), z.cols());
    block.selfadjointView<Eigen::Lower>().rankUpdate(z.transpose());
    zz.triangularView<Eigen::Lower>() += block.cast<double>();
    zy += (z.transpose() * y).cast<double>();
    z_sum += z.colwise().sum().transpose().cast<double>();
    y_sum += y.colwise().sum().transpose().cast<double>();
    count += static_cast<double>(z.rows());
  }
  void add(const NormalEquations& other) {
    zz.triangularView<Eigen::Lower>() += other.zz;
    zy += other.zy;
    z_sum += other.z_sum;
    y_sum += other.y_sum;
    count += other.count;
  }

  // The ridge solution on centred data: coefficients (R x outputs) and the intercept.
  bool solve(double ridge, Eigen::MatrixXd* coefficients, Eigen::VectorXd* intercept) const {
    const Eigen::VectorXd z_mean = z_sum / count;
    const Eigen::VectorXd y_mean = y_sum / count;
    Eigen::MatrixXd a = zz;
    a.triangularView<Eigen::Lower>() -= count * z_mean * z_mean.transpose();
    a.diagonal().array() += ridge * count;
    const Eigen::LLT<Eigen::MatrixXd, Eigen::Lower> llt(a);
    if (llt.info() != Eigen::Success) return false;
    *coefficients = llt.solve(zy - count * z_mean * y_mean.transpose());
    *intercept = y_mean - coefficients->transpose() * z_mean;
    return coefficients->allFinite() && intercept->allFinite();
  }
};

}  // namespace

tools::GlobalModelContents fit_global_model(const tools::BlobContents& c, const GlobalModelFitOptions& o) {
  const auto bad = [](const std::string& what) { throw std::invalid_argument("global model: " + what); };
  if (o.feature_count < 1 || o.feature_count > static_cast<int>(blob::kMaxGlobalFeatures))
    bad("random feature count not in 1..8192");
  if (o.ridge_candidates.empty() || o.ridge_candidates.size() > blob::kMaxRidgeCandidates)
    bad("1..8 regulariser candidates");
  for (const float l : o.ridge_candidates) {
    if (!(l > 0.0f) || !std::isfinite(l)) bad("regulariser candidates must be positive");
  }
  if (!(o.bandwidth_factor > 0.0f)) bad("bandwidth factor must be positive");
  const std::size_t n = c.pose_count();
  const int joints = c.skeleton.joint_count();
  const auto dim = static_cast<Eigen::Index>(c.feature_dimension());
  if (n == 0 || c.features.size() != n * static_cast<std::size_t>(dim)) bad("contents without poses or features");
  const auto rotation = [&](std::size_t pose, int joint) {
    return c.rotations[pose * static_cast<std::size_t>(joints) + static_cast<std::size_t>(joint)];
  };

  // Output joints (non-root, varying) and their mean rotations.
  tools::GlobalModelContents model;
  for (int j = 1; j < joints; ++j) {
    const Quat q0 = rotation(0, j);
    Eigen::Vector4d sum = Eigen::Vector4d::Zero();
    bool varies = false;
    for (std::size_t i = 0; i < n; ++i) {
      const Quat q = same_hemisphere(rotation(i, j), q0);
      varies = varies || (q.coeffs() - q0.coeffs()).cwiseAbs().maxCoeff() > 1e-6f;
      sum += q.coeffs().cast<double>();
    }
    if (!varies) continue;
    model.joints.push_back(static_cast<JointIndex>(j));
    model.mean_rotations.push_back(Quat(Eigen::Vector4f(sum.normalized().cast<float>())).normalized());
  }
  if (model.joints.empty()) bad("no joint varies in the database");
  const auto outputs = static_cast<Eigen::Index>(3 * model.joints.size());
  const auto r = static_cast<Eigen::Index>(o.feature_count);

  const SampleSplit split = split_samples(c, o);
  std::mt19937_64 random(o.seed);

  // Bandwidth from the median distance of random training pairs.
  std::vector<float> distances;
  {
    std::uniform_int_distribution<std::size_t> pick(0, split.training.size() - 1);
    const auto feature = [&](std::uint32_t pose) {
      return Eigen::Map<const Eigen::VectorXf>(
          c.features.data() + static_cast<std::size_t>(pose) * static_cast<std::size_t>(dim), dim);
    };
    for (int i = 0; i < 4000; ++i) {
      const std::uint32_t a = split.training[pick(random)], b = split.training[pick(random)];
      if (a != b) distances.push_back((feature(a) - feature(b)).norm());
    }
  }
  if (distances.empty()) bad("too few training samples for a bandwidth");
  std::nth_element(distances.begin(), distances.begin() + static_cast<std::ptrdiff_t>(distances.size() / 2),
                   distances.end());
  const float median = distances[distances.size() / 2];
  if (!(median > 0.0f)) bad("every training feature is the same");
  const float sigma = o.bandwidth_factor * median;

  // Frequencies and phases.
  MatrixXfR w(r, dim);
  Eigen::VectorXf phase(r);
  {
    std::normal_distribution<float> gauss(0.0f, 1.0f / sigma);
    std::uniform_real_distribution<float> uniform(0.0f, 2.0f * std::numbers::pi_v<float>);
    for (Eigen::Index i = 0; i < r; ++i) {
      for (Eigen::Index k = 0; k < dim; ++k) w(i, k) = gauss(random);
      phase(i) = uniform(random);
    }
  }
  const float scale = std::sqrt(2.0f / static_cast<float>(r));

  // Random features and targets of a run of samples.
  const auto features_of = [&](const std::vector<std::uint32_t>& poses, std::size_t begin, std::size_t end,
                               MatrixXfR* z, MatrixXfR* y) {
    const auto rows = static_cast<Eigen::Index>(end - begin);
    MatrixXfR x(rows, dim);
    y->resize(rows, outputs);
    for (Eigen::Index i = 0; i < rows; ++i) {
      const std::uint32_t p = poses[begin + static_cast<std::size_t>(i)];
      x.row(i) = Eigen::Map<const Eigen::RowVectorXf>(
          c.features.data() + static_cast<std::size_t>(p) * static_cast<std::size_t>(dim), dim);
      for (std::size_t o2 = 0; o2 < model.joints.size(); ++o2) {
        const Vec3 v = rotation_log(model.mean_rotations[o2].conjugate() * rotation(p, model.joints[o2]));
        y->row(i).segment<3>(static_cast<Eigen::Index>(3 * o2)) = v.transpose();
      }
    }
    *z = ((x * w.transpose()).rowwise() + phase.transpose()).array().cos() * scale;
  };
  const auto accumulate = [&](const std::vector<std::uint32_t>& poses, NormalEquations* into, const char* stage) {
    MatrixXfR z, y;
    for (std::size_t b = 0; b < poses.size(); b += static_cast<std::size_t>(kBlockRows)) {
      const std::size_t e = std::min(poses.size(), b + static_cast<std::size_t>(kBlockRows));
      features_of(poses, b, e, &z, &y);
      into->add(z, y);
      if (o.progress) o.progress(stage, static_cast<double>(e) / static_cast<double>(poses.size()));
    }
  };
  NormalEquations training(r, outputs), validation(r, outputs);
  accumulate(split.training, &training, "normal equations, training clips");

  // The regulariser, on the held-out clips.
  blob::GlobalModelRecord& record = model.record;
  record = {};
  record.seed = static_cast<std::uint32_t>(o.seed);
  record.bandwidth = sigma;
  record.bandwidth_factor = o.bandwidth_factor;
  record.ridge = o.ridge_candidates.front();
  Eigen::MatrixXd coefficients;
  Eigen::VectorXd intercept;
  if (!split.validation.empty()) {
    MatrixXfR zv, yv;
    features_of(split.validation, 0, split.validation.size(), &zv, &yv);
    float best = std::numeric_limits<float>::infinity();
    for (std::size_t ci = 0; ci < o.ridge_candidates.size(); ++ci) {
      const float lambda = o.ridge_candidates[ci];
      float error_deg = std::numeric_limits<float>::infinity();
      if (training.solve(lambda, &coefficients, &intercept)) {
        const MatrixXfR predicted = (zv * coefficients.cast<float>()).rowwise() + intercept.cast<float>().transpose();
        double sum = 0.0;
        for (Eigen::Index i = 0; i < predicted.rows(); ++i) {
          for (Eigen::Index j = 0; j < outputs; j += 3) {
            const Quat a = rotation_exp(predicted.row(i).segment<3>(j).transpose());
            const Quat b = rotation_exp(yv.row(i).segment<3>(j).transpose());
            sum += static_cast<double>(rotation_angle_between(a, b));
          }
        }
        error_deg =
            static_cast<float>(sum / static_cast<double>(predicted.rows() * (outputs / 3)) * 180.0 / std::numbers::pi);
      }
      record.candidate_ridge[ci] = lambda;
      record.candidate_rotation_deg[ci] = std::isfinite(error_deg) ? error_deg : -1.0f;
      if (error_deg < best) {
        best = error_deg;
        record.ridge = lambda;
        record.validation_rotation_deg = error_deg;
      }
      if (o.progress)
        o.progress("regulariser on held-out clips",
                   static_cast<double>(ci + 1) / static_cast<double>(o.ridge_candidates.size()));
    }
    record.candidate_count = static_cast<std::uint32_t>(o.ridge_candidates.size());
    record.validation_count = static_cast<std::uint32_t>(split.validation.size());
    accumulate(split.validation, &validation, "normal equations, held-out clips");
    training.add(validation);
  }
  if (!training.solve(record.ridge, &coefficients, &intercept)) bad("the ridge system is not positive definite");
  record.training_count = static_cast<std::uint32_t>(training.count);

  model.projection.assign(w.data(), w.data() + w.size());
  model.phases.assign(phase.data(), phase.data() + phase.size());
  MatrixXfR packed(r + 1, outputs);
  packed.topRows(r) = coefficients.cast<float>() * scale;
  packed.row(r) = intercept.cast<float>().transpose();
  model.coefficients.assign(packed.data(), packed.data() + packed.size());
  return model;
}

}  // namespace sparsecap::bake
