#include "sparsecap/core/local_regression.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace sparsecap {

namespace {

using Scratch = LocalRegressionScratch;
using MatM = Scratch::MatM;
using VecM = Scratch::VecM;
using Eigen::Index;

/// Eigenvalues below this fraction of the largest count as zero (rank decisions).
constexpr double kRankTolerance = 1e-12;

bool all_finite(const float* p, std::size_t n) {
  bool finite = true;  // no early exit: the comparison loop vectorises
  for (std::size_t i = 0; i < n; ++i) finite &= std::abs(p[i]) <= std::numeric_limits<float>::max();
  return finite;
}

/// The samples of a run, as plain pointers (row-major, packed).
struct Samples {
  const float* x = nullptr;
  const float* y = nullptr;
  const float* q = nullptr;
  int m = 0, din = 0, dout = 0;
  const float* xrow(int i) const { return x + static_cast<std::size_t>(i) * static_cast<std::size_t>(din); }
  const float* yrow(int i) const { return y + static_cast<std::size_t>(i) * static_cast<std::size_t>(dout); }
};

/// |a - b|^2 over n floats: eight float partial sums (independent, so the loop vectorises; each
/// adds at most kMaxRegressionOutput / 8 terms), added in double.
double squared_distance(const float* a, const float* b, int n) {
  float lanes[8] = {};
  int k = 0;
  for (; k + 8 <= n; k += 8) {
    for (int t = 0; t < 8; ++t) {
      const float d = a[k + t] - b[k + t];
      lanes[t] += d * d;
    }
  }
  double sum = 0.0;
  for (; k < n; ++k) {
    const double d = static_cast<double>(a[k]) - static_cast<double>(b[k]);
    sum += d * d;
  }
  for (const float lane : lanes) sum += static_cast<double>(lane);
  return sum;
}

/// For each of the `count` shifts x[k], the number of eigenvalues below it of the symmetric
/// tridiagonal matrix with diagonal d and squared off-diagonal e2 (Sturm sequence of the LDL^T
/// pivots). All shifts advance together: the divisions are independent, so they pipeline (and
/// vectorise) instead of waiting on each other.
void eigenvalues_below(const double* d, const double* e2, int n, const double* x, int count, double pivmin, double* q,
                       int* out_below) {
  for (int k = 0; k < count; ++k) {
    double v = d[0] - x[k];
    if (std::abs(v) < pivmin) v = -pivmin;
    q[k] = v;
    out_below[k] = v < 0.0 ? 1 : 0;
  }
  for (int i = 1; i < n; ++i) {
    const double di = d[i], ei = e2[i - 1];
    for (int k = 0; k < count; ++k) {
      double v = di - x[k] - ei / q[k];
      if (std::abs(v) < pivmin) v = -pivmin;
      q[k] = v;
      out_below[k] += v < 0.0 ? 1 : 0;
    }
  }
}

/// Tridiagonal LU with partial pivoting of T - lambda I (LAPACK dgttrf), pivots of magnitude
/// below pert raised to pert (inverse iteration wants a solvable, nearly singular system).
struct TridiagonalLu {
  double dl[Scratch::kM], d[Scratch::kM], du[Scratch::kM], du2[Scratch::kM];
  bool swapped[Scratch::kM];
  int n = 0;

  void factor(const double* diag, const double* off, int size, double lambda, double pert) {
    n = size;
    for (int i = 0; i < n; ++i) {
      d[i] = diag[i] - lambda;
      dl[i] = du[i] = i + 1 < n ? off[i] : 0.0;
      du2[i] = 0.0;
      swapped[i] = false;
    }
    auto raise = [pert](double& v) {
      if (std::abs(v) < pert) v = v < 0.0 ? -pert : pert;
    };
    for (int i = 0; i + 1 < n; ++i) {
      if (std::abs(d[i]) >= std::abs(dl[i])) {
        raise(d[i]);
        const double fact = dl[i] / d[i];
        dl[i] = fact;
        d[i + 1] -= fact * du[i];
      } else {
        swapped[i] = true;
        const double fact = d[i] / dl[i];
        d[i] = dl[i];
        dl[i] = fact;
        const double temp = du[i];
        du[i] = d[i + 1];
        d[i + 1] = temp - fact * d[i + 1];
        if (i + 2 < n) {
          du2[i] = du[i + 1];
          du[i + 1] = -fact * du[i + 1];
        }
        raise(d[i]);
      }
    }
    raise(d[n - 1]);
  }

  /// b = (T - lambda I)^-1 b (LAPACK dgttrs).
  template <typename Vector>
  void solve(Vector& b) const {
    for (int i = 0; i + 1 < n; ++i) {
      if (!swapped[i]) {
        b(i + 1) -= dl[i] * b(i);
      } else {
        const double temp = b(i);
        b(i) = b(i + 1);
        b(i + 1) = temp - dl[i] * b(i);
      }
    }
    b(n - 1) /= d[n - 1];
    if (n > 1) b(n - 2) = (b(n - 2) - du[n - 2] * b(n - 1)) / d[n - 2];
    for (int i = n - 3; i >= 0; --i) b(i) = (b(i) - du[i] * b(i + 1) - du2[i] * b(i + 2)) / d[i];
  }
};

/// The `count` largest eigenvalues (descending, into values) and their orthonormal eigenvectors
/// (columns of vectors, n x count) of the symmetric matrix whose lower triangle is a (n x n).
/// Householder tridiagonalisation (Eigen), bisection on Sturm counts for the eigenvalues,
/// inverse iteration for the eigenvectors of the tridiagonal matrix (reorthogonalised within
/// clusters, as LAPACK dstein), then the Householder reflectors one at a time. Only the few
/// leading pairs are needed, and Eigen's full solver spends most of its time on all of them
/// (and switches to a blocked, allocating Householder product above 48 rows). False when the
/// matrix or a result is not finite.
bool leading_eigen(Scratch& s, const MatM& a, int count, VecM& values, MatM& vectors) {
  const auto n = static_cast<int>(a.rows());
  count = std::min(count, n);
  values.resize(count);
  vectors.resize(n, count);
  double scale = 0.0;
  for (int j = 0; j < n; ++j) {
    for (int i = j; i < n; ++i) {
      if (!std::isfinite(a(i, j))) return false;
      scale = std::max(scale, std::abs(a(i, j)));
    }
  }
  if (!(scale > 0.0)) {  // the zero matrix
    values.setZero();
    vectors.setIdentity();
    return true;
  }
  double d[Scratch::kM], e[Scratch::kM], e2[Scratch::kM];
  if (n == 1) {
    d[0] = a(0, 0) / scale;
  } else {
    s.tridiagonal.compute(a * (1.0 / scale));
    s.diagonal = s.tridiagonal.diagonal();
    s.sub_diagonal = s.tridiagonal.subDiagonal();
    for (int i = 0; i < n; ++i) d[i] = s.diagonal(i);
    for (int i = 0; i + 1 < n; ++i) e[i] = s.sub_diagonal(i);
  }
  e[n - 1] = 0.0;

  // Gershgorin interval and tolerances (the matrix is scaled to entries of magnitude <= 1).
  constexpr double eps = std::numeric_limits<double>::epsilon();
  double lo = d[0], hi = d[0], max_e2 = 0.0;
  for (int i = 0; i < n; ++i) {
    const double radius = std::abs(e[i]) + (i > 0 ? std::abs(e[i - 1]) : 0.0);
    lo = std::min(lo, d[i] - radius);
    hi = std::max(hi, d[i] + radius);
    e2[i] = e[i] * e[i];
    max_e2 = std::max(max_e2, e2[i]);
  }
  const double norm = std::max(std::abs(lo), std::abs(hi));
  const double pivmin = std::numeric_limits<double>::min() * std::max(1.0, max_e2);
  const double abs_tol = 2.0 * eps * norm;
  lo -= abs_tol;
  hi += abs_tol;

  // Eigenvalues by bisection, all together, to a coarse tolerance: the k-th largest is the
  // (n - 1 - k)-th smallest. Inverse iteration and the Rayleigh quotient then refine them.
  double left[Scratch::kM], right[Scratch::kM], mid[Scratch::kM], q[Scratch::kM];
  int below[Scratch::kM];
  for (int k = 0; k < count; ++k) {
    left[k] = lo;
    right[k] = hi;
  }
  const double coarse_tol = 1e-9 * norm + abs_tol;
  const int iterations = static_cast<int>(std::ceil(std::log2(std::max((hi - lo) / coarse_tol, 2.0))));
  for (int iter = 0; iter < iterations; ++iter) {
    for (int k = 0; k < count; ++k) mid[k] = 0.5 * (left[k] + right[k]);
    eigenvalues_below(d, e2, n, mid, count, pivmin, q, below);
    for (int k = 0; k < count; ++k) {
      if (below[k] <= n - 1 - k) {
        left[k] = mid[k];
      } else {
        right[k] = mid[k];
      }
    }
  }

  // Eigenvectors of the tridiagonal matrix by inverse iteration at the coarse eigenvalue
  // (reorthogonalised against the earlier vectors of its cluster), eigenvalues as Rayleigh
  // quotients of the converged vectors.
  const double pert = eps * norm;
  const double cluster = 1e-3 * norm;
  TridiagonalLu lu;
  std::uint32_t seed = 0x9e3779b9u;
  for (int k = 0; k < count; ++k) {
    const double lambda = 0.5 * (left[k] + right[k]);
    mid[k] = lambda;
    lu.factor(d, e, n, lambda, pert);
    auto x = vectors.col(k);
    for (int i = 0; i < n; ++i) {  // a fixed pseudo-random start
      seed = seed * 1664525u + 1013904223u;
      x(i) = static_cast<double>(seed >> 8) * (1.0 / 16777216.0) - 0.5;
    }
    int first = k;  // the cluster of lambda among the pairs found so far
    while (first > 0 && mid[first - 1] - lambda <= cluster) --first;
    for (int iter = 0; iter < 4; ++iter) {
      for (int j = first; j < k; ++j) x -= vectors.col(j).dot(x) * vectors.col(j);
      if (iter == 3) break;  // the last pass only reorthogonalises
      x /= x.norm();
      lu.solve(x);
      const double length = x.norm();
      if (!(length > 0.0) || !std::isfinite(length)) return false;
      x /= length;
    }
    x /= x.norm();
    double rayleigh = 0.0;
    for (int i = 0; i < n; ++i) rayleigh += d[i] * x(i) * x(i) + (i + 1 < n ? 2.0 * e[i] * x(i) * x(i + 1) : 0.0);
    values(k) = rayleigh * scale;
  }
  // Rayleigh quotients of nearly equal eigenvalues may swap order by rounding.
  for (int k = 1; k < count; ++k) {
    for (int j = k; j > 0 && values(j) > values(j - 1); --j) {
      std::swap(values(j), values(j - 1));
      vectors.col(j).swap(vectors.col(j - 1));
    }
  }

  // vectors = Q * vectors, Q = H_0 H_1 ... H_{n-2}; H_k acts on rows k+1 .. n-1.
  if (n > 1) {
    const MatM& packed = s.tridiagonal.packedMatrix();
    const auto tau = s.tridiagonal.householderCoefficients();
    s.eigen_workspace.resize(count);
    for (int k = n - 2; k >= 0; --k) {
      const int rows = n - k - 1;
      vectors.bottomRows(rows).applyHouseholderOnTheLeft(packed.col(k).tail(rows - 1), tau(k),
                                                         s.eigen_workspace.data());
    }
  }
  return values.allFinite() && vectors.allFinite();
}

/// The order of the samples by (distance, index) in s.order[0 .. m).
void sort_by_distance(Scratch& s, const double* d, int m) {
  for (int i = 0; i < m; ++i) s.order[i] = i;
  std::sort(s.order, s.order + m, [d](int a, int b) { return d[a] < d[b] || (d[a] == d[b] && a < b); });
}

/// Writes the double accumulator acc (dout numbers) to the float output; false when a number
/// is not finite (nothing useful written then).
bool write_prediction(const Scratch& s, int dout, std::span<float> out) {
  for (int k = 0; k < dout; ++k) {
    const auto v = static_cast<float>(s.acc(k));
    if (!std::isfinite(v)) return false;
    out[static_cast<std::size_t>(k)] = v;
  }
  return true;
}

/// acc = mu_y + sum_i c_i (y_i - mu_y) with s.mu_y and s.coef.
void combine_centred(Scratch& s, const Samples& d) {
  double c_sum = 0.0;
  for (int i = 0; i < d.m; ++i) c_sum += s.coef(i);
  s.acc = s.mu_y * (1.0 - c_sum);
  for (int i = 0; i < d.m; ++i) {
    const double c = s.coef(i);
    const float* y = d.yrow(i);
    for (int k = 0; k < d.dout; ++k) s.acc(k) += c * static_cast<double>(y[k]);
  }
}

void mean_output(Scratch& s, const Samples& d) {
  s.mu_y.setZero(d.dout);
  for (int i = 0; i < d.m; ++i) {
    const float* y = d.yrow(i);
    for (int k = 0; k < d.dout; ++k) s.mu_y(k) += static_cast<double>(y[k]);
  }
  s.mu_y *= 1.0 / d.m;
}

/// The common end of the local solvers, from their s.coef: the prediction (combine_centred)
/// written to `out`, and `info` naming `method` and its `bases`. kSolverFailure (info untouched)
/// when a predicted number is not finite.
RegressionFallback finish_centred(Scratch& s, const Samples& d, std::span<float> out, RegressionMethod method,
                                  int bases, LocalRegressionInfo& info) {
  mean_output(s, d);
  combine_centred(s, d);
  if (!write_prediction(s, d.dout, out)) return RegressionFallback::kSolverFailure;
  info.used = method;
  info.bases = bases;
  return RegressionFallback::kNone;
}

// ---- nearest and blend ------------------------------------------------------------------------

void run_nearest(Scratch& s, const Samples& d, std::span<float> out, LocalRegressionInfo& info) {
  int best = 0;
  for (int i = 1; i < d.m; ++i) {
    if (s.distance(i) < s.distance(best)) best = i;
  }
  const float* y = d.yrow(best);
  std::copy(y, y + d.dout, out.begin());
  info.used = RegressionMethod::kNearest;
  info.bases = 1;
}

bool run_blend(Scratch& s, const Samples& d, const LocalRegressionConfig& c, std::span<float> out,
               LocalRegressionInfo& info) {
  const int b = c.blend_count == 0 ? d.m : std::min(c.blend_count, d.m);
  sort_by_distance(s, s.distance.data(), d.m);
  double mean_d = 0.0;
  for (int j = 0; j < b; ++j) mean_d += s.distance(s.order[j]);
  mean_d /= b;
  const double d_min = s.distance(s.order[0]);
  s.coef.setZero(d.m);
  double w_sum = 0.0;
  for (int j = 0; j < b; ++j) {
    const int i = s.order[j];
    double w = 1.0;
    if (mean_d > 0.0) {
      if (c.blend_weighting == BlendWeighting::kInverseDistance) {
        w = 1.0 / (s.distance(i) + static_cast<double>(c.blend_epsilon) * mean_d + 1e-30);
      } else {
        const double sigma_sq = static_cast<double>(c.blend_sigma_scale) * c.blend_sigma_scale * mean_d;
        w = std::exp(-(s.distance(i) - d_min) / (2.0 * sigma_sq));
      }
    }
    s.coef(i) = w;
    w_sum += w;
  }
  s.coef *= 1.0 / w_sum;
  s.acc.setZero(d.dout);
  for (int j = 0; j < b; ++j) {
    const int i = s.order[j];
    const double w = s.coef(i);
    const float* y = d.yrow(i);
    for (int k = 0; k < d.dout; ++k) s.acc(k) += w * static_cast<double>(y[k]);
  }
  info.used = RegressionMethod::kBlend;
  info.bases = b;
  return write_prediction(s, d.dout, out);
}

// ---- local linear (PCA) regression ---------------------------------------------------------------

RegressionFallback run_local_linear(Scratch& s, const Samples& d, const LocalRegressionConfig& c, std::span<float> out,
                                    LocalRegressionInfo& info) {
  if (d.m < 2) return RegressionFallback::kTooFewSamples;
  const int m = d.m, din = d.din;
  s.mu_x.setZero(din);
  for (int i = 0; i < m; ++i) {
    for (int k = 0; k < din; ++k) s.mu_x(k) += static_cast<double>(d.xrow(i)[k]);
  }
  s.mu_x *= 1.0 / m;
  s.xc.resize(m, din);
  for (int i = 0; i < m; ++i) {
    for (int k = 0; k < din; ++k) s.xc(i, k) = static_cast<double>(d.xrow(i)[k]) - s.mu_x(k);
  }
  s.qc.resize(din);
  for (int k = 0; k < din; ++k) s.qc(k) = static_cast<double>(d.q[k]) - s.mu_x(k);

  // Principal axes from the smaller Gram matrix.
  const bool by_samples = m <= din;
  if (by_samples) {
    s.kx.resize(m, m);
    s.kx.noalias() = s.xc * s.xc.transpose();
  } else {
    s.kx.resize(din, din);
    s.kx.noalias() = s.xc.transpose() * s.xc;
  }
  const double total = s.kx.trace();  // the sum of all eigenvalues
  if (!leading_eigen(s, s.kx, c.pca_max_components, s.lambda, s.u)) return RegressionFallback::kSolverFailure;
  const Index n = s.lambda.size();
  const double lambda_1 = s.lambda(0);
  if (!(total > 0.0) || !(lambda_1 > 0.0)) return RegressionFallback::kDegenerateInputs;
  int r = 0;
  double kept = 0.0;
  while (r < n && s.lambda(r) > kRankTolerance * lambda_1) {
    kept += s.lambda(r);
    ++r;
    if (kept >= static_cast<double>(c.pca_variance_fraction) * total) break;
  }
  const double gamma = static_cast<double>(c.pca_ridge) * lambda_1;

  // c = U_r (L_r + gamma)^-1 U_r^T X_c q_c  or  X_c V_r (L_r + gamma)^-1 V_r^T q_c.
  s.v0.resize(r);
  if (by_samples) {
    s.v1.noalias() = s.xc * s.qc;
    s.v0.noalias() = s.u.leftCols(r).transpose() * s.v1;
  } else {
    s.v0.noalias() = s.u.leftCols(r).transpose() * s.qc;
  }
  for (int k = 0; k < r; ++k) s.v0(k) /= s.lambda(k) + gamma;
  if (by_samples) {
    s.coef.noalias() = s.u.leftCols(r) * s.v0;
  } else {
    s.v1.noalias() = s.u.leftCols(r) * s.v0;  // din numbers
    s.coef.noalias() = s.xc * s.v1;
  }
  const RegressionFallback result = finish_centred(s, d, out, RegressionMethod::kLocalLinear, r, info);
  if (result == RegressionFallback::kNone) info.explained_variance = static_cast<float>(kept / total);
  return result;
}

// ---- kernel CCA regression -------------------------------------------------------------------------

/// Pairwise squared distances of m rows of width n into dist (full symmetric, zero diagonal).
void pairwise_squared(const float* rows, int m, int n, MatM& dist) {
  dist.resize(m, m);
  for (int i = 0; i < m; ++i) {
    dist(i, i) = 0.0;
    const float* a = rows + static_cast<std::size_t>(i) * static_cast<std::size_t>(n);
    for (int j = 0; j < i; ++j) {
      const float* b = rows + static_cast<std::size_t>(j) * static_cast<std::size_t>(n);
      const double v = squared_distance(a, b, n);
      dist(i, j) = v;
      dist(j, i) = v;
    }
  }
}

/// sigma^2 of the Gaussian kernel from the pairwise squared distances (see the header).
double kernel_width_sq(Scratch& s, const MatM& dist, KernelWidthRule rule, float scale) {
  const Index m = dist.rows();
  const Index pairs = m * (m - 1) / 2;
  double sigma_sq = 0.0;
  switch (rule) {
    case KernelWidthRule::kStandardDeviation: {
      double sum = 0.0;
      for (Index j = 0; j < m; ++j) {
        for (Index i = j + 1; i < m; ++i) sum += dist(i, j);
      }
      sigma_sq = sum / static_cast<double>(m * m);
      break;
    }
    case KernelWidthRule::kMeanDistance: {
      double sum = 0.0;
      for (Index j = 0; j < m; ++j) {
        for (Index i = j + 1; i < m; ++i) sum += std::sqrt(dist(i, j));
      }
      const double sigma = sum / static_cast<double>(pairs);
      sigma_sq = sigma * sigma;
      break;
    }
    case KernelWidthRule::kMedianDistance: {
      Index p = 0;
      for (Index j = 0; j < m; ++j) {
        for (Index i = j + 1; i < m; ++i) s.pair_distance[p++] = dist(i, j);
      }
      double* first = s.pair_distance;
      std::nth_element(first, first + pairs / 2, first + pairs);
      double median_sq = first[pairs / 2];
      if (pairs % 2 == 0) median_sq = 0.5 * (median_sq + *std::max_element(first, first + pairs / 2));
      sigma_sq = median_sq;  // the median of |d| is the square root of the median of d^2
      // For an even count the mean of the two middle squared distances is used.
      break;
    }
  }
  return sigma_sq * static_cast<double>(scale) * static_cast<double>(scale);
}

/// Turns squared distances into the Gaussian kernel and centres it: k = H K H. col_mean
/// receives the column means of the uncentred K and the return value is their mean.
double centred_kernel(MatM& k, double sigma_sq, VecM& col_mean) {
  const Index m = k.rows();
  const double f = -1.0 / (2.0 * sigma_sq);
  for (Index j = 0; j < m; ++j) {
    for (Index i = 0; i < m; ++i) k(i, j) = std::exp(f * k(i, j));
  }
  col_mean = k.colwise().mean().transpose();
  const double total = col_mean.mean();
  for (Index j = 0; j < m; ++j) {
    for (Index i = 0; i < m; ++i) k(i, j) += total - col_mean(i) - col_mean(j);
  }
  return total;
}

/// out = (k + kappa I)^-1 for a symmetric positive semi-definite k and kappa > 0 (Cholesky).
bool regularised_inverse(Scratch& s, const MatM& k, double kappa, MatM& out) {
  out = k;
  out.diagonal().array() += kappa;
  s.llt.compute(out);
  if (s.llt.info() != Eigen::Success) return false;
  out.setIdentity(k.rows(), k.rows());
  s.llt.solveInPlace(out);
  return out.allFinite();
}

RegressionFallback run_kernel_cca(Scratch& s, const Samples& d, const LocalRegressionConfig& c, std::span<float> out,
                                  LocalRegressionInfo& info) {
  if (d.m < 2) return RegressionFallback::kTooFewSamples;
  const int m = d.m;

  // Kernels and widths.
  pairwise_squared(d.x, m, d.din, s.kx);
  pairwise_squared(d.y, m, d.dout, s.ky);
  const double sigma_x_sq = kernel_width_sq(s, s.kx, c.kcca_width_rule, c.kcca_input_width_scale);
  const double sigma_y_sq = kernel_width_sq(s, s.ky, c.kcca_width_rule, c.kcca_output_width_scale);
  info.input_width = static_cast<float>(std::sqrt(sigma_x_sq));
  info.output_width = static_cast<float>(std::sqrt(sigma_y_sq));
  if (!(sigma_x_sq > 0.0) || !std::isfinite(sigma_x_sq)) return RegressionFallback::kDegenerateInputs;
  if (!(sigma_y_sq > 0.0) || !std::isfinite(sigma_y_sq)) return RegressionFallback::kDegenerateOutputs;
  const double kx_total = centred_kernel(s.kx, sigma_x_sq, s.col_mean);
  VecM& unused_mean = s.v2;
  centred_kernel(s.ky, sigma_y_sq, unused_mean);
  const double trace_x = s.kx.trace(), trace_y = s.ky.trace();
  if (!(trace_x > 1e-12 * m)) return RegressionFallback::kDegenerateInputs;
  if (!(trace_y > 1e-12 * m)) return RegressionFallback::kDegenerateOutputs;
  const double kappa_x = static_cast<double>(c.kcca_regularisation) * trace_x / m;
  const double kappa_y = static_cast<double>(c.kcca_regularisation) * trace_y / m;
  info.input_regularisation = static_cast<float>(kappa_x);
  info.output_regularisation = static_cast<float>(kappa_y);

  // (K + kappa I)^-1 and P = K (K + kappa I)^-1 = I - kappa (K + kappa I)^-1, by Cholesky.
  if (!regularised_inverse(s, s.kx, kappa_x, s.inv_x)) return RegressionFallback::kSolverFailure;
  if (!regularised_inverse(s, s.ky, kappa_y, s.p)) return RegressionFallback::kSolverFailure;
  s.p *= -kappa_y;
  s.p.diagonal().array() += 1.0;  // P_y
  s.t = s.inv_x * -kappa_x;
  s.t.diagonal().array() += 1.0;  // P_x

  // P_x = G G^T, G = Pi^T L D^1/2 (pivoted LDL^T; P_x is only semi-definite).
  s.ldlt.compute(s.t);
  if (s.ldlt.info() != Eigen::Success) return RegressionFallback::kSolverFailure;
  s.rhs = s.ldlt.matrixL();
  for (int k = 0; k < m; ++k) s.rhs.col(k) *= std::sqrt(std::max(s.ldlt.vectorD()(k), 0.0));
  s.g = s.ldlt.transpositionsP().transpose() * s.rhs;

  // M = G^T P_y G = E diag(rho^2) E^T.
  s.rhs.noalias() = s.p * s.g;
  s.m_mat.noalias() = s.g.transpose() * s.rhs;
  if (!leading_eigen(s, s.m_mat, c.kcca_bases, s.values, s.e)) return RegressionFallback::kSolverFailure;

  // l bases with rho_j > min correlation (values are rho^2, descending).
  // At most m - 1: the centring vector 1 lies in the null space of P_x.
  const double min_rho_sq =
      std::max(static_cast<double>(c.kcca_min_correlation) * c.kcca_min_correlation, kRankTolerance * s.values(0));
  int l = 0;
  while (l < std::min(static_cast<int>(s.values.size()), m - 1) && s.values(l) > min_rho_sq) ++l;
  if (l == 0) return RegressionFallback::kNoCorrelation;
  s.rho.resize(l);
  for (int j = 0; j < l; ++j) {
    s.rho(j) = std::sqrt(s.values(j));
    if (j < static_cast<int>(info.correlations.size()))
      info.correlations[static_cast<std::size_t>(j)] = static_cast<float>(s.rho(j));
  }

  // Reduced training data: Xbar = G E_l (= Kx A_hat), Ybar = P_y Xbar diag(1 / rho) (= Ky B_hat).
  s.xbar.resize(m, l);
  s.xbar.noalias() = s.g * s.e.leftCols(l);
  s.ybar.resize(m, l);
  s.ybar.noalias() = s.p * s.xbar;
  for (int j = 0; j < l; ++j) s.ybar.col(j) *= 1.0 / s.rho(j);

  // eq. 4: A^T = (Xbar^T Xbar + gamma_A I)^-1 Xbar^T Ybar.
  const double ridge = c.kcca_least_squares_ridge;
  s.gram.resize(l, l);
  s.gram.noalias() = s.xbar.transpose() * s.xbar;
  s.gram.diagonal().array() += ridge * s.gram.trace() / l;
  s.a_map.resize(l, l);
  s.a_map.noalias() = s.xbar.transpose() * s.ybar;
  s.ldlt.compute(s.gram);
  if (s.ldlt.info() != Eigen::Success) return RegressionFallback::kSolverFailure;
  s.ldlt.solveInPlace(s.a_map);  // now A^T

  // Query: x_bar(q) = A_hat^T k(q), A_hat = (Kx + kappa_x I)^-1 Ybar diag(1 / rho).
  const double f = -1.0 / (2.0 * sigma_x_sq);
  s.kq.resize(m);
  for (int i = 0; i < m; ++i) s.kq(i) = std::exp(f * squared_distance(d.q, d.xrow(i), d.din));
  const double kq_mean = s.kq.mean();
  s.kq.array() += kx_total - kq_mean;
  s.kq -= s.col_mean;
  s.v0.noalias() = s.inv_x * s.kq;
  s.v1.resize(l);
  s.v1.noalias() = s.ybar.transpose() * s.v0;
  s.v1.array() /= s.rho.array();  // x_bar(q)
  s.v2.resize(l);
  s.v2.noalias() = s.a_map.transpose() * s.v1;  // A x_bar(q)

  // eq. 5: y = mu_y + Y_c^T Ybar (Ybar^T Ybar + gamma_B I)^-1 A x_bar(q).
  s.gram.noalias() = s.ybar.transpose() * s.ybar;
  s.gram.diagonal().array() += ridge * s.gram.trace() / l;
  s.ldlt.compute(s.gram);
  if (s.ldlt.info() != Eigen::Success) return RegressionFallback::kSolverFailure;
  s.ldlt.solveInPlace(s.v2);
  s.coef.noalias() = s.ybar * s.v2;
  return finish_centred(s, d, out, RegressionMethod::kKernelCca, l, info);
}

}  // namespace

bool LocalRegressionConfig::validate() const {
  const auto method_index = static_cast<int>(method);
  if (method_index < 0 || method_index > static_cast<int>(RegressionMethod::kKernelCca)) return false;
  if (static_cast<int>(blend_weighting) > static_cast<int>(BlendWeighting::kGaussian)) return false;
  if (static_cast<int>(kcca_width_rule) > static_cast<int>(KernelWidthRule::kMedianDistance)) return false;
  if (blend_count < 0) return false;
  if (!(blend_epsilon > 0.0f) || !std::isfinite(blend_epsilon)) return false;
  if (!(blend_sigma_scale > 0.0f) || !std::isfinite(blend_sigma_scale)) return false;
  if (!(pca_variance_fraction > 0.0f && pca_variance_fraction <= 1.0f)) return false;
  if (pca_max_components < 1) return false;
  if (!(pca_ridge >= 0.0f) || !std::isfinite(pca_ridge)) return false;
  if (kcca_bases < 1 || kcca_bases > kMaxTrainingSamples) return false;
  if (!(kcca_input_width_scale > 0.0f) || !std::isfinite(kcca_input_width_scale)) return false;
  if (!(kcca_output_width_scale > 0.0f) || !std::isfinite(kcca_output_width_scale)) return false;
  if (!(kcca_regularisation > 0.0f) || !std::isfinite(kcca_regularisation)) return false;
  if (!(kcca_least_squares_ridge >= 0.0f) || !std::isfinite(kcca_least_squares_ridge)) return false;
  if (!(kcca_min_correlation >= 0.0f && kcca_min_correlation < 1.0f)) return false;
  return true;
}

bool LocalRegressionJob::validate() const {
  if (scratch == nullptr || !config.validate()) return false;
  if (m < 1 || m > kMaxTrainingSamples || din < 1 || din > kMaxRegressionInput || dout < 1 ||
      dout > kMaxRegressionOutput) {
    return false;
  }
  const auto um = static_cast<std::size_t>(m);
  const auto n_in = um * static_cast<std::size_t>(din);
  const auto n_out = um * static_cast<std::size_t>(dout);
  if (inputs.size() < n_in || outputs.size() < n_out || query.size() < static_cast<std::size_t>(din) ||
      out_prediction.size() < static_cast<std::size_t>(dout)) {
    return false;
  }
  if (!distances_sq.empty()) {
    if (distances_sq.size() < um) return false;
    for (std::size_t i = 0; i < um; ++i) {
      if (!(distances_sq[i] >= 0.0f) || !std::isfinite(distances_sq[i])) return false;
    }
  }
  return all_finite(inputs.data(), n_in) && all_finite(outputs.data(), n_out) &&
         all_finite(query.data(), static_cast<std::size_t>(din));
}

Result LocalRegressionJob::run() const {
  if (!validate()) return Result::invalid_argument;
  Scratch& s = *scratch;
  const Samples d{inputs.data(), outputs.data(), query.data(), m, din, dout};
  LocalRegressionInfo info{};
  info.requested = config.method;
  info.used = config.method;
  info.sample_count = m;

  // Distances for nearest and blend (and the fallback).
  s.distance.resize(m);
  for (int i = 0; i < m; ++i) {
    s.distance(i) = distances_sq.empty() ? squared_distance(d.xrow(i), d.q, din)
                                         : static_cast<double>(distances_sq[static_cast<std::size_t>(i)]);
  }

  RegressionFallback fallback = RegressionFallback::kNone;
  switch (config.method) {
    case RegressionMethod::kNearest: run_nearest(s, d, out_prediction, info); break;
    case RegressionMethod::kBlend:
      if (!run_blend(s, d, config, out_prediction, info)) fallback = RegressionFallback::kSolverFailure;
      break;
    case RegressionMethod::kLocalLinear: fallback = run_local_linear(s, d, config, out_prediction, info); break;
    case RegressionMethod::kKernelCca: fallback = run_kernel_cca(s, d, config, out_prediction, info); break;
  }
  if (fallback != RegressionFallback::kNone) {
    const LocalRegressionInfo partial = info;
    info = LocalRegressionInfo{};
    info.requested = partial.requested;
    info.sample_count = m;
    info.fallback = fallback;
    info.input_width = partial.input_width;
    info.output_width = partial.output_width;
    info.input_regularisation = partial.input_regularisation;
    info.output_regularisation = partial.output_regularisation;
    if (config.method == RegressionMethod::kBlend || !run_blend(s, d, config, out_prediction, info)) {
      // Blend itself failed (weights overflowed): the nearest sample is always finite.
      run_nearest(s, d, out_prediction, info);
    }
  }
  if (out_info != nullptr) *out_info = info;
  return Result::ok;
}

}  // namespace sparsecap
