// The local regression models: basic properties of nearest and blend, exact recovery of a
// linear map by local linear regression, kernel CCA against a textbook reference and against
// the baselines on a nonlinear map, degenerate input, and zero heap allocations in run().
//
// Allocation proof: every heap allocation of the process, malloc (which Eigen uses, not new)
// and operator new alike, is counted by the suites' shared counter (counting_allocator.h:
// glibc's malloc interposed, or the sanitizer's allocator hook under AddressSanitizer), on only
// around each run(), single-threaded, with no doctest assertion inside; the counter is shown to
// see an operator new and a malloc. EIGEN_RUNTIME_NO_MALLOC with malloc disallowed
// covers the Eigen code of this file as well; the library itself is compiled without it, which
// is why malloc is counted too.
#define EIGEN_RUNTIME_NO_MALLOC
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <limits>
#include <memory>
#include <random>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "counting_allocator.h"
#include "sparsecap/core/local_regression.h"

namespace {

// ---- data ------------------------------------------------------------------------------------------

using namespace sparsecap;
using MatD = Eigen::MatrixXd;
using VecD = Eigen::VectorXd;

/// A training set and held-out queries with their true outputs, all row-major floats.
struct Problem {
  int m = 0, din = 0, dout = 0, queries = 0;
  std::vector<float> x, y, qx, qy;
  const float* query(int q) const { return qx.data() + static_cast<std::size_t>(q) * static_cast<std::size_t>(din); }
  const float* truth(int q) const { return qy.data() + static_cast<std::size_t>(q) * static_cast<std::size_t>(dout); }
};

std::vector<float> squared_distances(const Problem& p, const float* q) {
  std::vector<float> d(static_cast<std::size_t>(p.m));
  for (int i = 0; i < p.m; ++i) {
    double s = 0.0;
    for (int k = 0; k < p.din; ++k) {
      const double t = static_cast<double>(p.x[static_cast<std::size_t>(i * p.din + k)]) - q[k];
      s += t * t;
    }
    d[static_cast<std::size_t>(i)] = static_cast<float>(s);
  }
  return d;
}

/// A job over problem p for query q (distances computed in the input space when with_distances).
struct JobRunner {
  const Problem& p;
  LocalRegressionScratch* scratch;
  std::vector<float> distances, prediction;
  LocalRegressionInfo info{};

  JobRunner(const Problem& problem, LocalRegressionScratch* s)
      : p(problem), scratch(s), prediction(static_cast<std::size_t>(problem.dout)) {}

  LocalRegressionJob job(const LocalRegressionConfig& config, const float* q, bool with_distances = true) {
    if (with_distances) distances = squared_distances(p, q);
    LocalRegressionJob j;
    j.config = config;
    j.inputs = p.x;
    j.outputs = p.y;
    if (with_distances) j.distances_sq = distances;
    j.m = p.m;
    j.din = p.din;
    j.dout = p.dout;
    j.query = std::span<const float>(q, static_cast<std::size_t>(p.din));
    j.out_prediction = prediction;
    j.scratch = scratch;
    j.out_info = &info;
    return j;
  }

  /// Root mean squared error over the held-out queries.
  double rms_error(const LocalRegressionConfig& config, int* out_fallbacks = nullptr) {
    double sum = 0.0;
    int fallbacks = 0;
    for (int q = 0; q < p.queries; ++q) {
      REQUIRE(job(config, p.query(q)).run() == Result::ok);
      if (info.fallback != RegressionFallback::kNone) ++fallbacks;
      for (int k = 0; k < p.dout; ++k) {
        const double e = static_cast<double>(prediction[static_cast<std::size_t>(k)]) - p.truth(q)[k];
        sum += e * e;
      }
    }
    if (out_fallbacks != nullptr) *out_fallbacks = fallbacks;
    return std::sqrt(sum / (static_cast<double>(p.queries) * p.dout));
  }
};

/// A problem of m samples and `queries` queries, drawn in that order by draw(xs, ys, count)
/// (which appends count inputs and outputs).
template <typename Draw>
Problem drawn_problem(int m, int queries, int din, int dout, Draw& draw) {
  Problem p;
  p.m = m;
  p.din = din;
  p.dout = dout;
  p.queries = queries;
  draw(p.x, p.y, m);
  draw(p.qx, p.qy, queries);
  return p;
}

/// Outputs as fixed random mixtures of six nonlinear functions of a 3-D latent point t drawn
/// from [-h, h]^3 (one local neighbourhood); inputs a fixed random linear embedding of t.
Problem nonlinear_problem(int m, int queries, int din, int dout, float h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(-h, h);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  constexpr int kLatent = 3, kFeatures = 6;
  std::vector<float> embed(static_cast<std::size_t>(din * kLatent)), mix(static_cast<std::size_t>(dout * kFeatures));
  for (float& v : embed) v = normal(rng) / std::sqrt(static_cast<float>(kLatent));
  for (float& v : mix) v = normal(rng) / std::sqrt(static_cast<float>(kFeatures));
  auto draw = [&](std::vector<float>& xs, std::vector<float>& ys, int count) {
    for (int s = 0; s < count; ++s) {
      float t[kLatent];
      for (float& v : t) v = uniform(rng);
      for (int a = 0; a < din; ++a) {
        float v = 0.0f;
        for (int k = 0; k < kLatent; ++k) v += embed[static_cast<std::size_t>(a * kLatent + k)] * t[k];
        xs.push_back(v);
      }
      const float f[kFeatures] = {std::sin(2 * t[0]), std::cos(2 * t[1]),    t[0] * t[1],
                                  t[2] * t[2],        std::sin(t[0] + t[2]), std::cos(3 * t[1])};
      for (int b = 0; b < dout; ++b) {
        float v = 0.0f;
        for (int k = 0; k < kFeatures; ++k) v += mix[static_cast<std::size_t>(b * kFeatures + k)] * f[k];
        ys.push_back(v);
      }
    }
  };
  return drawn_problem(m, queries, din, dout, draw);
}

/// Inputs on a random 5-D affine subspace of R^din, outputs an exactly affine map of them.
Problem linear_problem(int m, int queries, int din, int dout, int rank, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> embed(static_cast<std::size_t>(din * rank)), offset(static_cast<std::size_t>(din)),
      map(static_cast<std::size_t>(dout * din)), bias(static_cast<std::size_t>(dout));
  for (auto* v : {&embed, &offset, &map, &bias}) {
    for (float& e : *v) e = normal(rng);
  }
  auto draw = [&](std::vector<float>& xs, std::vector<float>& ys, int count) {
    for (int s = 0; s < count; ++s) {
      std::vector<float> t(static_cast<std::size_t>(rank));
      for (float& v : t) v = normal(rng);
      const std::size_t x0 = xs.size();
      for (int a = 0; a < din; ++a) {
        float v = offset[static_cast<std::size_t>(a)];
        for (int k = 0; k < rank; ++k)
          v += embed[static_cast<std::size_t>(a * rank + k)] * t[static_cast<std::size_t>(k)];
        xs.push_back(v);
      }
      for (int b = 0; b < dout; ++b) {
        double v = bias[static_cast<std::size_t>(b)];
        for (int a = 0; a < din; ++a)
          v += static_cast<double>(map[static_cast<std::size_t>(b * din + a)]) * xs[x0 + static_cast<std::size_t>(a)];
        ys.push_back(static_cast<float>(v));
      }
    }
  };
  return drawn_problem(m, queries, din, dout, draw);
}

/// Random inputs and noisy smooth outputs (for the comparison with the reference).
Problem random_problem(int m, int din, int dout, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> w(static_cast<std::size_t>(dout * din));
  for (float& v : w) v = normal(rng) / std::sqrt(static_cast<float>(din));
  Problem p;
  p.m = m;
  p.din = din;
  p.dout = dout;
  p.queries = 5;
  auto draw = [&](std::vector<float>& xs, std::vector<float>& ys, int count) {
    for (int s = 0; s < count; ++s) {
      const std::size_t x0 = xs.size();
      for (int a = 0; a < din; ++a) xs.push_back(normal(rng));
      for (int b = 0; b < dout; ++b) {
        float v = 0.0f;
        for (int a = 0; a < din; ++a)
          v += w[static_cast<std::size_t>(b * din + a)] * xs[x0 + static_cast<std::size_t>(a)];
        ys.push_back(std::tanh(v) + 0.1f * normal(rng));
      }
    }
  };
  draw(p.x, p.y, m);
  draw(p.qx, p.qy, p.queries);
  return p;
}

// ---- textbook kernel CCA regression (dynamic double matrices, no scratch) ---------------------------

MatD to_matrix(const float* rows, int m, int n) {
  MatD a(m, n);
  for (int i = 0; i < m; ++i) {
    for (int k = 0; k < n; ++k) a(i, k) = rows[i * n + k];
  }
  return a;
}

double reference_width_sq(const MatD& a, KernelWidthRule rule, double scale) {
  const Eigen::Index m = a.rows();
  std::vector<double> distances;
  for (Eigen::Index i = 0; i < m; ++i) {
    for (Eigen::Index j = i + 1; j < m; ++j) distances.push_back((a.row(i) - a.row(j)).norm());
  }
  double sigma_sq = 0.0;
  if (rule == KernelWidthRule::kStandardDeviation) {
    const Eigen::RowVectorXd mean = a.colwise().mean();
    sigma_sq = (a.rowwise() - mean).rowwise().squaredNorm().mean();
  } else if (rule == KernelWidthRule::kMeanDistance) {
    double s = 0.0;
    for (double d : distances) s += d;
    sigma_sq = std::pow(s / static_cast<double>(distances.size()), 2);
  } else {
    std::sort(distances.begin(), distances.end());
    const std::size_t n = distances.size();
    // The mean of the two middle squared distances for an even count (the solver's rule).
    sigma_sq = n % 2 == 1 ? std::pow(distances[n / 2], 2)
                          : 0.5 * (std::pow(distances[n / 2], 2) + std::pow(distances[n / 2 - 1], 2));
  }
  return sigma_sq * scale * scale;
}

MatD gaussian_kernel(const MatD& a, double sigma_sq) {
  MatD k(a.rows(), a.rows());
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    for (Eigen::Index j = 0; j < a.rows(); ++j)
      k(i, j) = std::exp(-(a.row(i) - a.row(j)).squaredNorm() / (2 * sigma_sq));
  }
  return k;
}

/// y(q) of the kernel CCA regression, written from the equations of the paper and of Melzer et
/// al.: the eigenproblem (Kx + kx I)^-1 Ky (Ky + ky I)^-1 Kx a = rho^2 a solved as it stands,
/// b = (Ky + ky I)^-1 Kx a / rho, reduced data by the kernel expansions, eq. 4 and eq. 5 by ridge
/// least squares with an unpenalised intercept.
VecD reference_kcca(const Problem& p, const float* query, const LocalRegressionConfig& c) {
  const int m = p.m;
  const MatD x = to_matrix(p.x.data(), m, p.din), y = to_matrix(p.y.data(), m, p.dout);
  const double sx = reference_width_sq(x, c.kcca_width_rule, c.kcca_input_width_scale);
  const double sy = reference_width_sq(y, c.kcca_width_rule, c.kcca_output_width_scale);
  const MatD kx_raw = gaussian_kernel(x, sx), ky_raw = gaussian_kernel(y, sy);
  const MatD h = MatD::Identity(m, m) - MatD::Constant(m, m, 1.0 / m);
  const MatD kx = h * kx_raw * h, ky = h * ky_raw * h;
  const double kappa_x = c.kcca_regularisation * kx.trace() / m;
  const double kappa_y = c.kcca_regularisation * ky.trace() / m;
  const MatD id = MatD::Identity(m, m);
  const MatD n = (kx + kappa_x * id).inverse() * ky * (ky + kappa_y * id).inverse() * kx;
  Eigen::EigenSolver<MatD> es(n);
  std::vector<std::pair<double, VecD>> pairs;
  for (int i = 0; i < m; ++i) pairs.emplace_back(es.eigenvalues()(i).real(), es.eigenvectors().col(i).real());
  std::sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  int l = 0;
  while (l < std::min(c.kcca_bases, m - 1) &&
         pairs[static_cast<std::size_t>(l)].first >
             static_cast<double>(c.kcca_min_correlation) * c.kcca_min_correlation) {
    ++l;
  }
  MatD alpha(m, l);
  VecD rho(l);
  for (int j = 0; j < l; ++j) {
    VecD a = pairs[static_cast<std::size_t>(j)].second;
    a /= std::sqrt(a.dot((kx * kx + kappa_x * kx) * a));
    alpha.col(j) = a;
    rho(j) = std::sqrt(pairs[static_cast<std::size_t>(j)].first);
  }
  const MatD beta = (ky + kappa_y * id).inverse() * kx * alpha * rho.cwiseInverse().asDiagonal();
  const MatD xbar = kx * alpha, ybar = ky * beta;  // rows: reduced samples
  const double ridge = c.kcca_least_squares_ridge;
  MatD gx = xbar.transpose() * xbar;
  gx += ridge * gx.trace() / l * MatD::Identity(l, l);
  const MatD a_map = ybar.transpose() * xbar * gx.inverse();  // eq. 4
  const VecD mu_y = y.colwise().mean().transpose();
  const VecD mu_ybar = ybar.colwise().mean().transpose();
  const MatD yc = y.rowwise() - mu_y.transpose();
  const MatD ybc = ybar.rowwise() - mu_ybar.transpose();
  MatD gy = ybc.transpose() * ybc;
  gy += ridge * gy.trace() / l * MatD::Identity(l, l);
  const MatD b_map = yc.transpose() * ybc * gy.inverse();  // eq. 5
  const VecD bias = mu_y - b_map * mu_ybar;
  VecD kq(m);
  for (int i = 0; i < m; ++i) {
    double d = 0.0;
    for (int k = 0; k < p.din; ++k) d += std::pow(static_cast<double>(query[k]) - x(i, k), 2);
    kq(i) = std::exp(-d / (2 * sx));
  }
  const VecD kq_centred = h * (kq - kx_raw * VecD::Constant(m, 1.0 / m));
  return bias + b_map * (a_map * (alpha.transpose() * kq_centred));
}

std::unique_ptr<LocalRegressionScratch> make_scratch() { return std::make_unique<LocalRegressionScratch>(); }

LocalRegressionConfig with_method(RegressionMethod method) {
  LocalRegressionConfig c;
  c.method = method;
  return c;
}

}  // namespace

// ---- nearest and blend --------------------------------------------------------------------------------

TEST_CASE("nearest returns the output of the nearest sample exactly") {
  auto scratch = make_scratch();
  const Problem p = random_problem(12, 7, 9, 11);
  JobRunner r(p, scratch.get());
  for (int q = 0; q < p.queries; ++q) {
    for (bool with_distances : {true, false}) {
      REQUIRE(r.job(with_method(RegressionMethod::kNearest), p.query(q), with_distances).run() == Result::ok);
      const std::vector<float> d = squared_distances(p, p.query(q));
      const auto best = static_cast<int>(std::min_element(d.begin(), d.end()) - d.begin());
      for (int k = 0; k < p.dout; ++k)
        CHECK(r.prediction[static_cast<std::size_t>(k)] == p.y[static_cast<std::size_t>(best * p.dout + k)]);
      CHECK(r.info.used == RegressionMethod::kNearest);
      CHECK(r.info.fallback == RegressionFallback::kNone);
    }
  }
  // The given distances rule, not the input space: make sample 3 the nearest by decree.
  std::vector<float> d(static_cast<std::size_t>(p.m), 5.0f);
  d[3] = 1.0f;
  LocalRegressionJob j = r.job(with_method(RegressionMethod::kNearest), p.query(0));
  j.distances_sq = d;
  REQUIRE(j.run() == Result::ok);
  for (int k = 0; k < p.dout; ++k)
    CHECK(r.prediction[static_cast<std::size_t>(k)] == p.y[static_cast<std::size_t>(3 * p.dout + k)]);
}

TEST_CASE("blend: identical outputs come back, weights follow the distances") {
  auto scratch = make_scratch();
  Problem p = random_problem(10, 5, 6, 12);
  for (int i = 1; i < p.m; ++i) {
    std::copy(p.y.begin(), p.y.begin() + p.dout, p.y.begin() + i * p.dout);
  }
  JobRunner r(p, scratch.get());
  for (BlendWeighting w : {BlendWeighting::kInverseDistance, BlendWeighting::kGaussian}) {
    LocalRegressionConfig c = with_method(RegressionMethod::kBlend);
    c.blend_weighting = w;
    REQUIRE(r.job(c, p.query(0)).run() == Result::ok);
    for (int k = 0; k < p.dout; ++k)
      CHECK(r.prediction[static_cast<std::size_t>(k)] ==
            doctest::Approx(p.y[static_cast<std::size_t>(k)]).epsilon(1e-6));
    CHECK(r.info.bases == p.m);
  }

  // Two samples with outputs 0 and 1: the nearer one dominates, equal distances give the mean,
  // blend_count = 1 gives the nearest.
  Problem two;
  two.m = 2;
  two.din = 1;
  two.dout = 1;
  two.x = {0.0f, 1.0f};
  two.y = {0.0f, 1.0f};
  JobRunner r2(two, scratch.get());
  const float q_near_first = 0.25f, q_middle = 0.5f;
  for (BlendWeighting w : {BlendWeighting::kInverseDistance, BlendWeighting::kGaussian}) {
    LocalRegressionConfig c = with_method(RegressionMethod::kBlend);
    c.blend_weighting = w;
    REQUIRE(r2.job(c, &q_near_first).run() == Result::ok);
    CHECK(r2.prediction[0] > 0.0f);
    CHECK(r2.prediction[0] < 0.5f);
    REQUIRE(r2.job(c, &q_middle).run() == Result::ok);
    CHECK(r2.prediction[0] == doctest::Approx(0.5f));
    c.blend_count = 1;
    REQUIRE(r2.job(c, &q_near_first).run() == Result::ok);
    CHECK(r2.prediction[0] == 0.0f);
    CHECK(r2.info.bases == 1);
  }
  // Inverse distance: w_i = 1 / (d_i + eps), eps = 1e-3 * mean d.
  LocalRegressionConfig c = with_method(RegressionMethod::kBlend);
  REQUIRE(r2.job(c, &q_near_first).run() == Result::ok);
  const double d0 = 0.0625, d1 = 0.5625, eps = 1e-3 * (d0 + d1) / 2;
  const double w0 = 1 / (d0 + eps), w1 = 1 / (d1 + eps);
  CHECK(r2.prediction[0] == doctest::Approx(w1 / (w0 + w1)).epsilon(1e-6));
}

// ---- local linear regression ---------------------------------------------------------------------------

/// Root mean square of the true outputs of the held-out queries.
double output_rms(const Problem& p) {
  double sum = 0.0;
  for (float v : p.qy) sum += static_cast<double>(v) * v;
  return std::sqrt(sum / static_cast<double>(p.qy.size()));
}

TEST_CASE("local linear regression recovers an exactly linear map") {
  auto scratch = make_scratch();
  SUBCASE("m <= din: principal axes from the m x m Gram matrix, default config") {
    const Problem p = linear_problem(16, 50, 35, 152, 5, 21);
    JobRunner r(p, scratch.get());
    const double relative = r.rms_error(with_method(RegressionMethod::kLocalLinear)) / output_rms(p);
    MESSAGE("linear map, m = 16, rank 5: relative rms error " << relative << ", components " << r.info.bases);
    CHECK(relative < 1e-5);
    CHECK(r.info.bases == 5);
    CHECK(r.info.explained_variance > 0.999f);
  }
  SUBCASE("m > din: principal axes from the din x din covariance, every component, no ridge") {
    const Problem p = linear_problem(64, 50, 12, 40, 12, 22);
    LocalRegressionConfig c = with_method(RegressionMethod::kLocalLinear);
    c.pca_variance_fraction = 1.0f;
    c.pca_max_components = 12;
    c.pca_ridge = 0.0f;
    JobRunner r(p, scratch.get());
    const double relative = r.rms_error(c) / output_rms(p);
    MESSAGE("linear map, m = 64, din = 12: relative rms error " << relative);
    CHECK(relative < 1e-5);
    CHECK(r.info.bases == 12);
    // The default ridge (1e-6 of the largest eigenvalue) shrinks the weakest directions a little.
    c.pca_ridge = LocalRegressionConfig{}.pca_ridge;
    const double with_ridge = r.rms_error(c) / output_rms(p);
    MESSAGE("  with the default ridge: " << with_ridge);
    CHECK(with_ridge < 1e-3);
  }
  SUBCASE("a factorial design: five exactly equal principal variances") {
    // t in {-1, 1}^5, all 32 corners, on an orthonormal 5-frame of R^35: the centred Gram
    // matrix has the eigenvalue 32 five times, so its eigenvectors are any basis of that space.
    std::mt19937 rng(24);
    std::normal_distribution<double> normal(0.0, 1.0);
    MatD frame(35, 5);
    for (Eigen::Index i = 0; i < frame.size(); ++i) frame.data()[i] = normal(rng);
    frame = Eigen::HouseholderQR<MatD>(frame).householderQ() * MatD::Identity(35, 5);
    MatD map(20, 35);
    for (Eigen::Index i = 0; i < map.size(); ++i) map.data()[i] = normal(rng);
    Problem p;
    p.m = 32;
    p.din = 35;
    p.dout = 20;
    p.queries = 10;
    auto add = [&](std::vector<float>& xs, std::vector<float>& ys, const VecD& t) {
      const VecD x = frame * t + VecD::Constant(35, 0.5);
      const VecD y = map * x;
      for (double v : x) xs.push_back(static_cast<float>(v));
      for (double v : y) ys.push_back(static_cast<float>(v));
    };
    for (int corner = 0; corner < 32; ++corner) {
      VecD t(5);
      for (int k = 0; k < 5; ++k) t(k) = (corner >> k) & 1 ? 1.0 : -1.0;
      add(p.x, p.y, t);
    }
    for (int q = 0; q < p.queries; ++q) add(p.qx, p.qy, VecD::Random(5));
    JobRunner r(p, scratch.get());
    const double relative = r.rms_error(with_method(RegressionMethod::kLocalLinear)) / output_rms(p);
    MESSAGE("factorial design: relative rms error " << relative);
    CHECK(relative < 1e-5);
    CHECK(r.info.bases == 5);
  }
  SUBCASE("fewer components than the map needs: no longer exact, still finite") {
    const Problem p = linear_problem(16, 20, 35, 20, 5, 23);
    LocalRegressionConfig c = with_method(RegressionMethod::kLocalLinear);
    c.pca_max_components = 2;
    JobRunner r(p, scratch.get());
    const double relative = r.rms_error(c) / output_rms(p);
    CHECK(r.info.bases == 2);
    CHECK(std::isfinite(relative));
    CHECK(relative > 1e-2);
  }
}

// ---- kernel CCA --------------------------------------------------------------------------------------

TEST_CASE("kernel CCA matches the textbook reference") {
  auto scratch = make_scratch();
  struct Shape {
    int m, din, dout;
  };
  double worst = 0.0;
  for (const Shape s :
       {Shape{3, 4, 5}, Shape{8, 7, 12}, Shape{16, 35, 152}, Shape{33, 21, 40}, Shape{50, 42, 64}, Shape{64, 42, 96}}) {
    for (KernelWidthRule rule :
         {KernelWidthRule::kStandardDeviation, KernelWidthRule::kMeanDistance, KernelWidthRule::kMedianDistance}) {
      const Problem p = random_problem(s.m, s.din, s.dout, static_cast<unsigned>(100 + s.m + static_cast<int>(rule)));
      LocalRegressionConfig c = with_method(RegressionMethod::kKernelCca);
      c.kcca_width_rule = rule;
      c.kcca_bases = std::min(5, s.m - 1);
      JobRunner r(p, scratch.get());
      for (int q = 0; q < p.queries; ++q) {
        REQUIRE(r.job(c, p.query(q)).run() == Result::ok);
        REQUIRE(r.info.fallback == RegressionFallback::kNone);
        CHECK(r.info.bases == c.kcca_bases);
        const VecD want = reference_kcca(p, p.query(q), c);
        double scale = 0.0, diff = 0.0;
        for (int k = 0; k < p.dout; ++k) {
          scale = std::max(scale, std::abs(want(k)));
          diff = std::max(diff, std::abs(want(k) - r.prediction[static_cast<std::size_t>(k)]));
        }
        const double relative = diff / std::max(scale, 1e-3);
        worst = std::max(worst, relative);
        CHECK_MESSAGE(relative < 1e-4, "m " << s.m << " din " << s.din << " dout " << s.dout << " rule "
                                            << static_cast<int>(rule) << " query " << q << ": " << relative);
      }
    }
  }
  MESSAGE("largest relative difference to the reference: " << worst);
}

TEST_CASE("kernel CCA recovers a nonlinear map better than local linear regression and blend") {
  auto scratch = make_scratch();
  for (int m : {16, 32}) {
    double kcca = 0.0, linear = 0.0, blend = 0.0, nearest = 0.0;
    for (unsigned seed = 1; seed <= 3; ++seed) {
      const Problem p = nonlinear_problem(m, 200, 35, 152, 1.0f, seed);
      JobRunner r(p, scratch.get());
      int fallbacks = -1;
      kcca += r.rms_error(with_method(RegressionMethod::kKernelCca), &fallbacks);
      CHECK(fallbacks == 0);
      CHECK(r.info.bases == 5);
      linear += r.rms_error(with_method(RegressionMethod::kLocalLinear));
      blend += r.rms_error(with_method(RegressionMethod::kBlend));
      nearest += r.rms_error(with_method(RegressionMethod::kNearest));
    }
    MESSAGE("held-out rms error, m = " << m << ": kernel CCA " << kcca / 3 << ", local linear " << linear / 3
                                       << ", blend " << blend / 3 << ", nearest " << nearest / 3);
    const double margin = m == 16 ? 0.9 : 0.75;
    CHECK(kcca < margin * linear);
    CHECK(kcca < margin * blend);
    CHECK(kcca < margin * nearest);
  }
}

TEST_CASE("kernel CCA reports widths, regularisation and correlations") {
  auto scratch = make_scratch();
  const Problem p = nonlinear_problem(16, 1, 35, 152, 1.0f, 5);
  JobRunner r(p, scratch.get());
  LocalRegressionConfig c = with_method(RegressionMethod::kKernelCca);
  c.kcca_bases = 8;
  REQUIRE(r.job(c, p.query(0)).run() == Result::ok);
  CHECK(r.info.used == RegressionMethod::kKernelCca);
  CHECK(r.info.requested == RegressionMethod::kKernelCca);
  CHECK(r.info.bases == 8);
  CHECK(r.info.sample_count == 16);
  CHECK(r.info.input_width > 0.0f);
  CHECK(r.info.output_width > 0.0f);
  CHECK(r.info.input_regularisation > 0.0f);
  for (std::size_t j = 0; j < 8; ++j) {
    CHECK(r.info.correlations[j] > 0.0f);
    CHECK(r.info.correlations[j] < 1.0f);
    if (j > 0) CHECK(r.info.correlations[j] <= r.info.correlations[j - 1]);
  }
  // More bases than the data has: capped at m - 1.
  c.kcca_bases = 40;
  REQUIRE(r.job(c, p.query(0)).run() == Result::ok);
  CHECK(r.info.bases == 15);
}

// ---- degenerate input ----------------------------------------------------------------------------------

/// The prediction of r's last run is the first sample's output (where the samples' outputs
/// are all equal, or there is one sample).
void check_predicts_first_output(const JobRunner& r, const Problem& p) {
  for (int k = 0; k < p.dout; ++k)
    CHECK(r.prediction[static_cast<std::size_t>(k)] == doctest::Approx(p.y[static_cast<std::size_t>(k)]));
}

TEST_CASE("degenerate training sets fall back to blend") {
  auto scratch = make_scratch();
  for (RegressionMethod method : {RegressionMethod::kLocalLinear, RegressionMethod::kKernelCca}) {
    CAPTURE(static_cast<int>(method));
    SUBCASE("one sample") {
      Problem p = random_problem(1, 6, 8, 31);
      JobRunner r(p, scratch.get());
      REQUIRE(r.job(with_method(method), p.query(0)).run() == Result::ok);
      CHECK(r.info.fallback == RegressionFallback::kTooFewSamples);
      CHECK(r.info.used == RegressionMethod::kBlend);
      CHECK(r.info.requested == method);
      check_predicts_first_output(r, p);
    }
    SUBCASE("identical inputs") {
      Problem p = random_problem(9, 6, 8, 32);
      for (int i = 1; i < p.m; ++i) std::copy(p.x.begin(), p.x.begin() + p.din, p.x.begin() + i * p.din);
      JobRunner r(p, scratch.get());
      REQUIRE(r.job(with_method(method), p.query(0)).run() == Result::ok);
      CHECK(r.info.fallback == RegressionFallback::kDegenerateInputs);
      CHECK(r.info.used == RegressionMethod::kBlend);
      // Equal distances: the plain mean of the outputs.
      for (int k = 0; k < p.dout; ++k) {
        double mean = 0.0;
        for (int i = 0; i < p.m; ++i) mean += p.y[static_cast<std::size_t>(i * p.dout + k)];
        CHECK(r.prediction[static_cast<std::size_t>(k)] == doctest::Approx(mean / p.m).epsilon(1e-5));
      }
    }
    SUBCASE("identical samples") {
      Problem p = random_problem(5, 6, 8, 33);
      for (int i = 1; i < p.m; ++i) {
        std::copy(p.x.begin(), p.x.begin() + p.din, p.x.begin() + i * p.din);
        std::copy(p.y.begin(), p.y.begin() + p.dout, p.y.begin() + i * p.dout);
      }
      JobRunner r(p, scratch.get());
      REQUIRE(r.job(with_method(method), p.query(0)).run() == Result::ok);
      CHECK(r.info.fallback != RegressionFallback::kNone);
      check_predicts_first_output(r, p);
    }
  }
  SUBCASE("identical outputs, varied inputs: kernel CCA has nothing to correlate") {
    Problem p = random_problem(9, 6, 8, 34);
    for (int i = 1; i < p.m; ++i) std::copy(p.y.begin(), p.y.begin() + p.dout, p.y.begin() + i * p.dout);
    JobRunner r(p, scratch.get());
    REQUIRE(r.job(with_method(RegressionMethod::kKernelCca), p.query(0)).run() == Result::ok);
    CHECK(r.info.fallback == RegressionFallback::kDegenerateOutputs);
    check_predicts_first_output(r, p);
    // Local linear regression needs no output variance: it predicts the constant.
    REQUIRE(r.job(with_method(RegressionMethod::kLocalLinear), p.query(0)).run() == Result::ok);
    CHECK(r.info.fallback == RegressionFallback::kNone);
    check_predicts_first_output(r, p);
  }
  SUBCASE("two samples: one basis") {
    Problem p = random_problem(2, 6, 8, 35);
    JobRunner r(p, scratch.get());
    REQUIRE(r.job(with_method(RegressionMethod::kKernelCca), p.query(0)).run() == Result::ok);
    CHECK(r.info.fallback == RegressionFallback::kNone);
    CHECK(r.info.bases == 1);
    for (float v : r.prediction) CHECK(std::isfinite(v));
  }
  SUBCASE("a median width of zero (most pairs identical)") {
    Problem p = random_problem(6, 3, 4, 36);
    for (int i = 1; i < 5; ++i) {
      std::copy(p.x.begin(), p.x.begin() + p.din, p.x.begin() + i * p.din);
    }
    LocalRegressionConfig c = with_method(RegressionMethod::kKernelCca);
    c.kcca_width_rule = KernelWidthRule::kMedianDistance;
    JobRunner r(p, scratch.get());
    REQUIRE(r.job(c, p.query(0)).run() == Result::ok);
    CHECK(r.info.fallback == RegressionFallback::kDegenerateInputs);
    for (float v : r.prediction) CHECK(std::isfinite(v));
  }
}

TEST_CASE("extreme magnitudes: finite predictions, never a crash") {
  auto scratch = make_scratch();
  for (const float magnitude : {1e-30f, 1e18f, 1e30f}) {
    Problem p = random_problem(12, 6, 8, 37);
    for (float& v : p.x) v *= magnitude;
    for (float& v : p.qx) v *= magnitude;
    JobRunner r(p, scratch.get());
    for (RegressionMethod method : {RegressionMethod::kNearest, RegressionMethod::kBlend,
                                    RegressionMethod::kLocalLinear, RegressionMethod::kKernelCca}) {
      CAPTURE(magnitude);
      CAPTURE(static_cast<int>(method));
      REQUIRE(r.job(with_method(method), p.query(0), false).run() == Result::ok);
      for (float v : r.prediction) CHECK(std::isfinite(v));
    }
  }
  // Extreme settings of kernel CCA: nearly unregularised (all correlations near 1) and heavily.
  const Problem p = nonlinear_problem(40, 3, 35, 152, 1.0f, 38);
  JobRunner r(p, scratch.get());
  for (const float kappa : {1e-7f, 1e-4f, 100.0f}) {
    LocalRegressionConfig c = with_method(RegressionMethod::kKernelCca);
    c.kcca_regularisation = kappa;
    c.kcca_bases = kMaxTrainingSamples;
    c.kcca_least_squares_ridge = 0.0f;
    c.kcca_min_correlation = 0.0f;
    CAPTURE(kappa);
    const double rms = r.rms_error(c);
    CHECK(std::isfinite(rms));
    CHECK(r.info.bases <= p.m - 1);
  }
}

TEST_CASE("invalid arguments are rejected before anything is written") {
  auto scratch = make_scratch();
  Problem p = random_problem(8, 6, 8, 41);
  JobRunner r(p, scratch.get());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  auto expect_invalid = [&](const LocalRegressionJob& j) {
    std::fill(r.prediction.begin(), r.prediction.end(), 7.0f);
    CHECK_FALSE(j.validate());
    CHECK(j.run() == Result::invalid_argument);
    for (float v : r.prediction) CHECK(v == 7.0f);
  };
  for (RegressionMethod method : {RegressionMethod::kNearest, RegressionMethod::kBlend, RegressionMethod::kLocalLinear,
                                  RegressionMethod::kKernelCca}) {
    const LocalRegressionConfig c = with_method(method);
    CHECK(r.job(c, p.query(0)).validate());
    std::vector<float> bad_query(p.query(0), p.query(0) + p.din);
    bad_query[2] = nan;
    expect_invalid(r.job(c, bad_query.data()));
    bad_query[2] = inf;
    expect_invalid(r.job(c, bad_query.data()));
    {
      Problem q = p;
      q.x[5] = nan;
      JobRunner rq(q, scratch.get());
      LocalRegressionJob j = rq.job(c, q.query(0));
      j.out_prediction = r.prediction;
      expect_invalid(j);
      q.x[5] = 0.0f;
      q.y[3] = inf;
      JobRunner ry(q, scratch.get());
      j = ry.job(c, q.query(0));
      j.out_prediction = r.prediction;
      expect_invalid(j);
    }
    // One broken field (or distance) at a time on an otherwise valid job.
    const auto broken = [&](auto&& edit) {
      LocalRegressionJob j = r.job(c, p.query(0));
      edit(j);
      expect_invalid(j);
    };
    broken([](LocalRegressionJob& j) { j.m = 0; });
    broken([](LocalRegressionJob& j) { j.m = kMaxTrainingSamples + 1; });
    broken([](LocalRegressionJob& j) { j.din = kMaxRegressionInput + 1; });
    broken([](LocalRegressionJob& j) { j.dout = kMaxRegressionOutput + 1; });
    broken([](LocalRegressionJob& j) { j.scratch = nullptr; });
    broken([](LocalRegressionJob& j) { j.inputs = j.inputs.first(j.inputs.size() - 1); });
    broken([](LocalRegressionJob& j) { j.outputs = j.outputs.first(j.outputs.size() - 1); });
    broken([](LocalRegressionJob& j) { j.query = j.query.first(j.query.size() - 1); });
    broken([](LocalRegressionJob& j) { j.distances_sq = j.distances_sq.first(j.distances_sq.size() - 1); });
    broken([&](LocalRegressionJob&) { r.distances[1] = -1.0f; });
    broken([&](LocalRegressionJob&) { r.distances[1] = nan; });
    LocalRegressionJob j = r.job(c, p.query(0));
    LocalRegressionJob short_out = j;
    std::vector<float> small(static_cast<std::size_t>(p.dout - 1));
    short_out.out_prediction = small;
    CHECK_FALSE(short_out.validate());
    CHECK(short_out.run() == Result::invalid_argument);
  }
  // Config ranges.
  LocalRegressionConfig c;
  CHECK(c.validate());
  auto bad = [&](auto&& edit) {
    LocalRegressionConfig e;
    edit(e);
    CHECK_FALSE(e.validate());
    LocalRegressionJob j = r.job(e, p.query(0));
    expect_invalid(j);
  };
  bad([](LocalRegressionConfig& e) { e.method = static_cast<RegressionMethod>(9); });
  bad([](LocalRegressionConfig& e) { e.blend_count = -1; });
  bad([](LocalRegressionConfig& e) { e.blend_epsilon = 0.0f; });
  bad([](LocalRegressionConfig& e) { e.pca_variance_fraction = 1.5f; });
  bad([](LocalRegressionConfig& e) { e.pca_max_components = 0; });
  bad([](LocalRegressionConfig& e) { e.kcca_bases = 0; });
  bad([](LocalRegressionConfig& e) { e.kcca_bases = kMaxTrainingSamples + 1; });
  bad([](LocalRegressionConfig& e) { e.kcca_regularisation = 0.0f; });
  bad([&](LocalRegressionConfig& e) { e.kcca_input_width_scale = nan; });
  bad([](LocalRegressionConfig& e) { e.kcca_min_correlation = 1.0f; });
  bad([](LocalRegressionConfig& e) { e.kcca_width_rule = static_cast<KernelWidthRule>(3); });
}

// ---- allocation-free, and fast -------------------------------------------------------------------------

TEST_CASE("run() allocates nothing: 1,000 solves of every method, every size and fallback") {
  auto scratch = make_scratch();
  // Sizes around Eigen's internal thresholds (LLT blocks from 32, Householder blocks past 48)
  // and the maxima, plus degenerate sets.
  struct Case {
    Problem p;
    std::vector<std::vector<float>> distances;
  };
  std::vector<Case> cases;
  for (const int m : {1, 2, 5, 16, 31, 32, 33, 48, 49, 50, 64}) {
    const int din = m % 2 == 0 ? kMaxRegressionInput : 35;
    const int dout = m >= 49 ? kMaxRegressionOutput : 152;
    cases.push_back({random_problem(m, din, dout, static_cast<unsigned>(500 + m)), {}});
  }
  {
    Problem same = random_problem(12, 35, 152, 601);
    for (int i = 1; i < same.m; ++i)
      std::copy(same.x.begin(), same.x.begin() + same.din, same.x.begin() + i * same.din);
    cases.push_back({same, {}});
  }
  for (Case& c : cases) {
    for (int q = 0; q < c.p.queries; ++q) c.distances.push_back(squared_distances(c.p, c.p.query(q)));
  }
  std::vector<float> prediction(kMaxRegressionOutput);
  LocalRegressionInfo info;
  const KernelWidthRule rules[] = {KernelWidthRule::kStandardDeviation, KernelWidthRule::kMeanDistance,
                                   KernelWidthRule::kMedianDistance};
  for (RegressionMethod method : {RegressionMethod::kNearest, RegressionMethod::kBlend, RegressionMethod::kLocalLinear,
                                  RegressionMethod::kKernelCca}) {
    // Warm-up outside the markers (first-touch of lazily initialised library state, if any).
    long allocations = 0;
    int fallbacks = 0;
    for (int n = 0; n < 1000; ++n) {
      const Case& c = cases[static_cast<std::size_t>(n) % cases.size()];
      const int q = (n / static_cast<int>(cases.size())) % c.p.queries;
      LocalRegressionJob j;
      j.config.method = method;
      j.config.kcca_width_rule = rules[n % 3];
      j.config.blend_weighting = n % 2 == 0 ? BlendWeighting::kInverseDistance : BlendWeighting::kGaussian;
      j.inputs = c.p.x;
      j.outputs = c.p.y;
      if (n % 4 != 3) j.distances_sq = c.distances[static_cast<std::size_t>(q)];
      j.m = c.p.m;
      j.din = c.p.din;
      j.dout = c.p.dout;
      j.query = std::span<const float>(c.p.query(q), static_cast<std::size_t>(c.p.din));
      j.out_prediction = prediction;
      j.scratch = scratch.get();
      j.out_info = &info;
      Eigen::internal::set_is_malloc_allowed(false);
      sparsecap::test::start_counting_allocations();
      const Result result = j.run();
      allocations += sparsecap::test::stop_counting_allocations();
      Eigen::internal::set_is_malloc_allowed(true);
      REQUIRE(result == Result::ok);
      if (info.fallback != RegressionFallback::kNone) ++fallbacks;
    }
    MESSAGE("method " << static_cast<int>(method) << ": 1000 solves, " << fallbacks << " fell back, " << allocations
                      << " allocations (counted through " << std::string(sparsecap::test::allocation_counting_method())
                      << ")");
    CHECK(allocations == 0);
  }
  // The counter works: an operator new and a malloc are seen.
  CHECK(sparsecap::test::count_probe_allocations() == 2);
}

TEST_CASE("micro-benchmark (printed, not asserted)") {
  auto scratch = make_scratch();
  struct Shape {
    int m, din, dout;
  };
  for (const Shape s : {Shape{16, 35, 152}, Shape{32, 35, 152}, Shape{64, 35, 152}, Shape{64, 42, 512}}) {
    const Problem p = nonlinear_problem(s.m, 8, s.din, s.dout, 1.0f, 77);
    JobRunner r(p, scratch.get());
    for (RegressionMethod method : {RegressionMethod::kNearest, RegressionMethod::kBlend,
                                    RegressionMethod::kLocalLinear, RegressionMethod::kKernelCca}) {
      const int reps = method == RegressionMethod::kNearest || method == RegressionMethod::kBlend ? 2000 : 200;
      std::vector<std::vector<float>> distances;
      for (int q = 0; q < p.queries; ++q) distances.push_back(squared_distances(p, p.query(q)));
      // Best of five batches, in processor time (std::clock): the machine may be shared.
      double us = std::numeric_limits<double>::infinity();
      for (int batch = 0; batch < 5; ++batch) {
        const std::clock_t start = std::clock();
        for (int n = 0; n < reps; ++n) {
          const int q = n % p.queries;
          LocalRegressionJob j = r.job(with_method(method), p.query(q), false);
          j.distances_sq = distances[static_cast<std::size_t>(q)];
          REQUIRE(j.run() == Result::ok);
        }
        us = std::min(us, 1e6 * static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC / reps);
      }
      std::printf("local regression m=%2d din=%2d dout=%3d  %-12s %9.1f us/solve\n", s.m, s.din, s.dout,
                  method == RegressionMethod::kNearest       ? "nearest"
                  : method == RegressionMethod::kBlend       ? "blend"
                  : method == RegressionMethod::kLocalLinear ? "local-linear"
                                                             : "kernel-cca",
                  us);
    }
  }
}
