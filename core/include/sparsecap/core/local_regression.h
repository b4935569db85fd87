// The online local model of the per-frame pipeline (paper 5.1-5.2, docs/method.md "Local
// model"): from m training pairs (x_i, y_i), the database poses near this frame's query, predict
// the output y of the query x. Four methods, chosen per run: the nearest sample, a weighted
// blend, local linear (PCA) regression and the paper's local kernel CCA regression.
//
// As a job (ozz style): caller-owned spans, validate() then run(). Every matrix the solvers need
// lives in a LocalRegressionScratch sized at compile time for kMaxTrainingSamples,
// kMaxRegressionInput and kMaxRegressionOutput (limits.h); run() never allocates and never
// throws. Storage is float; the solvers work in double.
//
// Notation: X (m x din) and Y (m x dout) hold the samples as rows, q is the query, d_i the
// squared feature distance of sample i to this frame's query, 1 the all-ones m-vector and
// H = I - 1 1^T / m the centring matrix. Quaternion outputs must already share one hemisphere;
// the prediction is not renormalised (the caller owns the output layout).
//
// ---- nearest   y = y_n, n = argmin_i d_i (lowest index on ties).
//
// ---- blend     y = sum_i w_i y_i / sum_i w_i over the b = blend_count nearest samples (all m
//   when blend_count is 0), with either
//     kInverseDistance  w_i = 1 / (d_i + eps),  eps = blend_epsilon * mean_b(d) + 1e-30
//     kGaussian         w_i = exp(-(d_i - d_min) / (2 s^2)),  s^2 = blend_sigma_scale^2 * mean_b(d)
//   (mean_b over the blended samples; d are squared distances, so the first weight is an inverse
//   squared distance). When every blended d_i is 0 the weights are equal.
//
// ---- local linear (PCA) regression
//   mu_x, mu_y the sample means, X_c = X - 1 mu_x^T, Y_c = Y - 1 mu_y^T. Principal axes of X_c
//   from the smaller of X_c^T X_c (din x din) and X_c X_c^T (m x m), eigenvalues
//   lambda_1 >= lambda_2 >= ...; keep the r leading components, r the fewest whose eigenvalues
//   sum to pca_variance_fraction of the total, r <= pca_max_components, lambda_r > 1e-12 lambda_1.
//   Scores z = V_r^T (x - mu_x) (V_r the unit axes). Ridge least squares
//     W = argmin sum_i |y_i - mu_y - W z_i|^2 + gamma |W|_F^2,  gamma = pca_ridge * lambda_1,
//   so W = Y_c^T Z (Lambda_r + gamma I)^-1 (Z^T Z = Lambda_r), and y = mu_y + W z(q).
//
// ---- local kernel CCA regression (Melzer, Reiter & Bischof 2003; paper eq. 3-5)
//   Kernels  K_x(i,j) = exp(-|x_i - x_j|^2 / (2 sigma_x^2)), K_y likewise with sigma_y, both
//   centred: Kx = H K_x H, Ky = H K_y H. Widths (kcca_width_rule, times kcca_*_width_scale):
//     kStandardDeviation  sigma^2 = (1/m) sum_i |x_i - mu|^2 = (1/2m^2) sum_ij |x_i - x_j|^2, the
//                         total standard deviation of the samples (the paper's rule; default)
//     kMeanDistance       sigma = mean of |x_i - x_j| over the pairs i < j
//     kMedianDistance     sigma = median of |x_i - x_j| over the pairs i < j (even count: sigma^2 =
//                         the mean of the two middle squared distances)
//   Regularisation kappa_x = kcca_regularisation * trace(Kx) / m, kappa_y likewise.
//   Canonical directions: the regularised problem
//     max  a^T Kx Ky b   s.t.  a^T (Kx^2 + kappa_x Kx) a = 1,  b^T (Ky^2 + kappa_y Ky) b = 1
//   whose stationarity conditions are Ky b = rho (Kx + kappa_x I) a and
//   Kx a = rho (Ky + kappa_y I) b, i.e.
//     (Kx + kappa_x I)^-1 Ky (Ky + kappa_y I)^-1 Kx a = rho^2 a.                            (*)
//   Solution: with g = Kx a (the canonical variates of the training inputs) and
//     P_x = Kx (Kx + kappa_x I)^-1 = I - kappa_x (Kx + kappa_x I)^-1,  P_y likewise (Cholesky),
//   (*) reads P_x P_y g = rho^2 g and a = (Kx + kappa_x I)^-1 P_y g / rho^2. With the pivoted
//   factorisation P_x = G G^T (G = Pi^T L D^1/2, LDL^T: P_x is only semi-definite) the symmetric
//   m x m eigenproblem
//     M = G^T P_y G = E diag(rho_1^2 >= rho_2^2 >= ...) E^T
//   gives g_j = G e_j, and the constraint holds for unit e_j:
//     a^T (Kx^2 + kappa_x Kx) a = a^T (Kx + kappa_x I) g = g^T P_y g / rho^2 = e^T e = 1.
//   (A part of a along 1, the null space of Kx, changes nothing below: k(q) sums to zero.)
//   Keep the l <= min(kcca_bases, m - 1) leading pairs with rho_j > kcca_min_correlation and
//   rho_j^2 > 1e-12 rho_1^2 (m - 1: centring leaves P_x the null vector 1). Reduced data (paper: x_bar = X_hat^T
//   x_tilde):
//     x_bar_i = A_hat^T Kx e_i  = (G E_l)^T e_i                      (training input i)
//     y_bar_i = B_hat^T Ky e_i  = (P_y X_bar diag(1/rho))^T e_i      (training output i),
//                               B_hat = (Ky + kappa_y I)^-1 Kx A_hat diag(1/rho)
//     x_bar(q) = A_hat^T k(q),  A_hat = (Kx + kappa_x I)^-1 Ybar diag(1/rho),
//                k(q) = H (k_q - K_x 1 / m),  k_q = (k(q, x_1) .. k(q, x_m))^T,
//   i.e. the query kernel vector centred exactly like the training kernel. x_bar and y_bar have
//   zero mean over the samples. Then ridge least squares (gamma = kcca_least_squares_ridge times
//   the mean diagonal of the Gram matrix):
//     eq. 4  A = argmin sum_i |A x_bar_i - y_bar_i|^2 + gamma_A |A|^2  = Ybar^T Xbar (Xbar^T Xbar + gamma_A I)^-1
//     eq. 5  B = argmin sum_i |mu_y + B y_bar_i - y_i|^2 + gamma_B |B|^2 = Y_c^T Ybar (Ybar^T Ybar + gamma_B I)^-1
//   (the intercept mu_y is not penalised; with centred y_bar it is exactly the mean output), and
//     y(q) = mu_y + B A x_bar(q)      (paper: y = B X_hat^T x_tilde with the mapping A inside).
//   B is never formed: the solver evaluates Y_c^T (Ybar ((Ybar^T Ybar + gamma_B I)^-1 (A x_bar))).
//
// Fallback: kLocalLinear and kKernelCca fall back to blend (and say so in LocalRegressionInfo)
// when m < 2, when the inputs (or, for kernel CCA, the outputs) do not vary, when no canonical
// correlation exceeds kcca_min_correlation, or when a decomposition fails or the prediction is
// not finite. run() still returns ok then.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/result.h"

namespace sparsecap {

/// The local model of one run.
enum class RegressionMethod : std::uint8_t {
  kNearest = 0,      ///< output of the nearest sample
  kBlend = 1,        ///< weighted average of the nearest samples
  kLocalLinear = 2,  ///< PCA of the inputs, then ridge least squares
  kKernelCca = 3,    ///< the paper's kernel CCA regression
};

/// Weights of the blend (see the header comment).
enum class BlendWeighting : std::uint8_t {
  kInverseDistance = 0,  ///< w_i = 1 / (d_i + eps)
  kGaussian = 1,         ///< w_i = exp(-(d_i - d_min) / (2 s^2))
};

/// How the Gaussian kernel widths of kernel CCA follow from the samples.
enum class KernelWidthRule : std::uint8_t {
  kStandardDeviation = 0,  ///< sigma^2 = mean squared distance to the mean (the paper's rule)
  kMeanDistance = 1,       ///< sigma = mean pairwise distance
  kMedianDistance = 2,     ///< sigma = median pairwise distance
};

/// Why a run did not use the method it was asked for.
enum class RegressionFallback : std::uint8_t {
  kNone = 0,               ///< the requested method ran
  kTooFewSamples = 1,      ///< m < 2
  kDegenerateInputs = 2,   ///< the inputs do not vary (zero variance or zero kernel width)
  kDegenerateOutputs = 3,  ///< the outputs do not vary (kernel CCA only)
  kNoCorrelation = 4,      ///< no canonical correlation above kcca_min_correlation
  kSolverFailure = 5,      ///< a decomposition failed or the prediction was not finite
};

/// Every parameter of the local models, with its default.
struct LocalRegressionConfig {
  RegressionMethod method = RegressionMethod::kKernelCca;

  // ---- blend (also the fallback of the regressions)
  /// Samples blended, nearest first; 0 blends all m.
  int blend_count = 0;
  BlendWeighting blend_weighting = BlendWeighting::kInverseDistance;
  /// kInverseDistance: eps relative to the mean blended squared distance, > 0.
  float blend_epsilon = 1e-3f;
  /// kGaussian: the width s relative to the root mean blended squared distance, > 0.
  float blend_sigma_scale = 1.0f;

  // ---- local linear (PCA) regression
  /// Fraction of the input variance the kept components explain, in (0, 1].
  float pca_variance_fraction = 0.99f;
  /// Most components kept, >= 1.
  int pca_max_components = 8;
  /// Ridge gamma relative to the largest eigenvalue, >= 0.
  float pca_ridge = 1e-6f;

  // ---- kernel CCA regression
  /// Canonical bases l kept (paper Fig. 9: 5), 1..kMaxTrainingSamples; fewer when m is small.
  int kcca_bases = 5;
  KernelWidthRule kcca_width_rule = KernelWidthRule::kStandardDeviation;
  /// Multipliers of sigma_x and sigma_y, > 0.
  float kcca_input_width_scale = 1.0f;
  float kcca_output_width_scale = 1.0f;
  /// kappa relative to trace(K) / m (the mean eigenvalue of the centred kernel), > 0. Since
  /// lambda_max <= trace(K), cond(K + kappa I) <= 1 + m / kcca_regularisation (1281 for m = 64).
  float kcca_regularisation = 0.05f;
  /// Ridge of eq. 4 and eq. 5 relative to the mean diagonal of their Gram matrices, >= 0.
  float kcca_least_squares_ridge = 1e-6f;
  /// Canonical correlations at or below this are not used as bases, in [0, 1).
  float kcca_min_correlation = 1e-6f;

  /// True when every field lies in its documented range.
  bool validate() const;
};

/// What one run did; all fields are written by every successful run().
struct LocalRegressionInfo {
  RegressionMethod requested = RegressionMethod::kKernelCca;
  RegressionMethod used = RegressionMethod::kKernelCca;  ///< kBlend after a fallback
  RegressionFallback fallback = RegressionFallback::kNone;
  int sample_count = 0;
  /// kNearest 1, kBlend the samples blended, kLocalLinear the components, kKernelCca the bases.
  int bases = 0;
  /// kLocalLinear: explained variance fraction of the kept components; else 0.
  float explained_variance = 0.0f;
  /// kKernelCca: sigma_x, sigma_y, kappa_x, kappa_y and rho_1 .. rho_l (up to 8); else 0.
  float input_width = 0.0f;
  float output_width = 0.0f;
  float input_regularisation = 0.0f;
  float output_regularisation = 0.0f;
  std::array<float, 8> correlations{};
};

/// Work memory of LocalRegressionJob, sized at compile time (about 600 KB: keep it off the
/// stack, e.g. std::make_unique at start-up or a member of a long-lived object). One scratch
/// serves one run at a time; its contents between runs are meaningless.
struct LocalRegressionScratch {
  static constexpr int kM = kMaxTrainingSamples;
  using MatM = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kM, kM>;
  using VecM = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kM, 1>;
  using MatMX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kM, kMaxRegressionInput>;
  using VecX = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxRegressionInput, 1>;
  using VecY = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxRegressionOutput, 1>;

  // Decompositions (Eigen's, on the compile-time maxima above, so none of them allocates). The
  // symmetric eigenproblems use Householder tridiagonalisation, bisection and inverse iteration
  // for the few leading pairs (residuals ~1e-15 |A|, ~1e-9 |A| inside clusters of eigenvalues
  // closer than that), several times faster than a full decomposition at m = 64.
  Eigen::Tridiagonalization<MatM> tridiagonal;
  Eigen::LLT<MatM> llt;
  Eigen::LDLT<MatM> ldlt;
  VecM diagonal;
  Eigen::Tridiagonalization<MatM>::SubDiagonalType sub_diagonal;
  VecM eigen_workspace;

  // Matrices and vectors of the solvers.
  MatM kx, ky;            ///< centred kernels (PCA: the Gram matrix)
  MatM inv_x, p;          ///< (Kx + kappa_x I)^-1, P_y
  MatM t, g, rhs, m_mat;  ///< P_x, G, products, M
  MatM u, e;              ///< eigenvectors of the PCA Gram matrix, of M
  MatM xbar, ybar;        ///< reduced training inputs and outputs (m x l)
  MatM gram, a_map;       ///< l x l normal equations; A^T
  VecM lambda, values;    ///< eigenvalues, descending
  VecM rho, col_mean, kq, v0, v1, v2, coef, distance;
  MatMX xc;  ///< centred inputs (PCA)
  VecX mu_x, qc;
  VecY mu_y, acc;
  int order[kM] = {};
  double pair_distance[kM * (kM - 1) / 2] = {};
};

/// One solve of the local model.
struct LocalRegressionJob {
  LocalRegressionConfig config{};
  /// m x din training inputs, row-major (sample i at [i * din, (i + 1) * din)).
  std::span<const float> inputs;
  /// m x dout training outputs, row-major, quaternions already in one hemisphere.
  std::span<const float> outputs;
  /// m squared feature distances of the samples to this frame's query (for nearest and blend);
  /// empty: the squared distances |x_i - q|^2 in the input space are used.
  std::span<const float> distances_sq;
  int m = 0;
  int din = 0;
  int dout = 0;
  /// din numbers.
  std::span<const float> query;
  /// Output, at least dout numbers.
  std::span<float> out_prediction;
  LocalRegressionScratch* scratch = nullptr;
  /// Optional: what the run did.
  LocalRegressionInfo* out_info = nullptr;

  /// True when the config is valid, 1 <= m <= kMaxTrainingSamples, 1 <= din <=
  /// kMaxRegressionInput, 1 <= dout <= kMaxRegressionOutput, the spans are large enough,
  /// every input, output, distance and query number is finite, distances are >= 0 and the
  /// scratch is set.
  bool validate() const;
  /// Writes the prediction into out_prediction (and *out_info); invalid_argument when validate()
  /// is false (nothing written). A regression that cannot be fitted falls back to blend and
  /// still returns ok (see out_info->fallback). Never allocates, never throws.
  Result run() const;
};

}  // namespace sparsecap
