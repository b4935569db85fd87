// sparsecap-blob-bench: bake, open and query benchmarks of the motion database blob.
//
// For each database size (synthetic data, tools/blob/synthetic_database.h) or for an existing
// blob (--blob), reports: bake time, open-to-ready time (map + verify, both levels), bytes per
// pose, and per-query latency percentiles of the mapped kd-tree (exact, and best-first with
// several leaf budgets, with recall@k against the exact answer), of the brute-force scan of the
// mapped features and of nanoflann on the same full-dimension points in memory.
//
//   sparsecap-blob-bench --sizes 10000,100000,1000000 --json results.json
//   sparsecap-blob-bench --blob db.blob --query-noise 0.1
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/json_rows.h"
#include "sparsecap/tools/nanoflann_points.h"
#include "sparsecap/tools/synthetic_database.h"

namespace {

using namespace sparsecap;
using Clock = std::chrono::steady_clock;

double us_since(Clock::time_point t) { return std::chrono::duration<double, std::micro>(Clock::now() - t).count(); }

struct Args {
  std::vector<std::uint32_t> sizes{10000, 100000};
  std::string blob;
  std::vector<int> ks{8, 16};
  std::vector<std::uint32_t> leaves{16, 32, 64, 128, 256};
  float epsilon = 0.0f;
  std::uint32_t queries = 1000;
  double query_noise = 0.1;
  bool isotropic = false;
  int leaf_size = 16;
  int pca_dimension = 0;
  bool no_brute = false;
  bool no_nanoflann = false;
  std::string json;
  std::string work_dir = std::filesystem::temp_directory_path().string();
};

struct Row {
  std::uint32_t db_poses = 0;
  int k = 0;
  std::string impl;
  double p50_us = 0, p99_us = 0, max_us = 0, recall = -1;
  double leaves = 0, full_distances = 0;
};
struct Metric {
  std::uint32_t db_poses = 0;
  std::string name;
  double value = 0;
};

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(
      std::min<double>(static_cast<double>(v.size() - 1), std::ceil(p * static_cast<double>(v.size())) - 1));
  return v[i];
}

/// nanoflann over the full-dimension standardised features in memory (pose order).
using FeatureCloud = tools::NanoflannPoints;
using FullTree = tools::NanoflannTree;

class Bench {
 public:
  explicit Bench(const Args& a) : a_(a) {}

  /// Runs every query with one implementation; fills the row and, when truth is given, recall.
  template <typename F>
  void measure(std::uint32_t n, int k, const std::string& impl, const std::vector<float>& queries, int dim, F&& search,
               const std::vector<std::vector<std::uint32_t>>* truth,
               std::vector<std::vector<std::uint32_t>>* out_results) {
    const std::size_t count = queries.size() / static_cast<std::size_t>(dim);
    std::vector<double> times;
    times.reserve(count);
    double hits = 0, leaves = 0, fulls = 0;
    std::vector<std::uint32_t> result(static_cast<std::size_t>(k));
    for (std::size_t i = 0; i < count; ++i) {
      KnnStats stats;
      const auto t = Clock::now();
      search(queries.data() + i * static_cast<std::size_t>(dim), result.data(), stats);
      times.push_back(us_since(t));
      leaves += stats.leaves_visited;
      fulls += stats.full_distances;
      if (truth != nullptr) {
        for (const std::uint32_t p : result) hits += std::count((*truth)[i].begin(), (*truth)[i].end(), p) > 0 ? 1 : 0;
      }
      if (out_results != nullptr) out_results->push_back(result);
    }
    Row r;
    r.db_poses = n;
    r.k = k;
    r.impl = impl;
    r.p50_us = percentile(times, 0.50);
    r.p99_us = percentile(times, 0.99);
    r.max_us = percentile(times, 1.0);
    r.recall = truth != nullptr ? hits / (static_cast<double>(k) * static_cast<double>(count)) : -1;
    r.leaves = leaves / static_cast<double>(count);
    r.full_distances = fulls / static_cast<double>(count);
    std::printf("  %8u  k=%-2d %-22s p50 %9.1f us  p99 %9.1f us  max %9.1f us  leaves %8.1f  full %8.1f  recall %s\n",
                n, k, impl.c_str(), r.p50_us, r.p99_us, r.max_us, r.leaves, r.full_distances,
                r.recall < 0 ? "-" : std::to_string(r.recall).substr(0, 5).c_str());
    std::fflush(stdout);
    rows_.push_back(r);
  }

  void metric(std::uint32_t n, const std::string& name, double value) {
    std::printf("  %8u  %-14s %12.3f\n", n, name.c_str(), value);
    metrics_.push_back({n, name, value});
  }

  /// Opens the blob file at both verification levels (best of three, page cache warm).
  bool open_metrics(std::uint32_t n, const std::string& path) {
    for (const BlobVerifyLevel level : {BlobVerifyLevel::kStructure, BlobVerifyLevel::kFull}) {
      double best = 1e300;
      for (int rep = 0; rep < 3; ++rep) {
        platform::Database db;
        BlobErrorDetail error;
        platform::DatabaseOpenOptions o;
        o.verify_level = level;
        const auto t = Clock::now();
        const Result r = db.open(path.c_str(), o, &error);
        best = std::min(best, us_since(t) / 1000.0);
        if (failed(r)) {
          char text[512];
          format_blob_error(error, text);
          std::fprintf(stderr, "sparsecap-blob-bench: %s: %s\n", path.c_str(), text);
          return false;
        }
      }
      metric(n, level == BlobVerifyLevel::kFull ? "open_ms_full" : "open_ms_structure", best);
    }
    return true;
  }

  /// Every query implementation on an open blob; features (pose order) for nanoflann.
  void queries(const BlobView& view, const std::vector<float>& queries, const std::vector<float>* features) {
    const std::uint32_t n = view.pose_count();
    const int dim = view.feature_dimension();
    std::unique_ptr<FeatureCloud> cloud;
    std::unique_ptr<FullTree> full_tree;
    if (!a_.no_nanoflann && features != nullptr) {
      const auto t = Clock::now();
      cloud = std::make_unique<FeatureCloud>(FeatureCloud::packed(*features, static_cast<std::size_t>(dim)));
      full_tree = std::make_unique<FullTree>(dim, *cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
      metric(n, "nanoflann_build_s", us_since(t) / 1e6);
    }
    for (const int k : a_.ks) {
      std::vector<std::vector<std::uint32_t>> truth;
      std::vector<Neighbour> out(static_cast<std::size_t>(k));
      const auto run_job = [&](std::uint32_t max_leaves) {
        return [&, max_leaves](const float* q, std::uint32_t* result, KnnStats& stats) {
          KnnSearchJob job;
          job.blob = &view;
          job.query = {q, static_cast<std::size_t>(dim)};
          job.k = k;
          job.epsilon = max_leaves == 0 ? 0.0f : a_.epsilon;
          job.max_leaves = max_leaves;
          job.out_neighbours = out;
          job.out_stats = &stats;
          if (failed(job.run())) throw std::runtime_error("kNN job failed");
          for (int i = 0; i < k; ++i) result[i] = out[static_cast<std::size_t>(i)].pose;
        };
      };
      measure(n, k, "blob-exact", queries, dim, run_job(0), nullptr, &truth);
      for (const std::uint32_t budget : a_.leaves) {
        measure(n, k, "blob-approx-L" + std::to_string(budget), queries, dim, run_job(budget), &truth, nullptr);
      }
      if (!a_.no_brute) {
        measure(
            n, k, "brute", queries, dim,
            [&](const float* q, std::uint32_t* result, KnnStats&) {
              BruteForceKnnJob job;
              job.blob = &view;
              job.query = {q, static_cast<std::size_t>(dim)};
              job.k = k;
              job.out_neighbours = out;
              if (failed(job.run())) throw std::runtime_error("brute-force job failed");
              for (int i = 0; i < k; ++i) result[i] = out[static_cast<std::size_t>(i)].pose;
            },
            &truth, nullptr);
      }
      if (full_tree) {
        std::vector<float> distances(static_cast<std::size_t>(k));
        measure(
            n, k, "nanoflann-full-D", queries, dim,
            [&](const float* q, std::uint32_t* result, KnnStats&) {
              full_tree->knnSearch(q, static_cast<std::size_t>(k), result, distances.data());
            },
            &truth, nullptr);
      }
    }
  }

  void write_json(const std::string& path) const {
    std::vector<tools::JsonRow> rows;
    for (const Metric& m : metrics_) {
      tools::JsonRow row;
      row["db_poses"] = m.db_poses;
      row["metric"] = m.name;
      row[m.name] = tools::json_rounded(m.value, 6);
      row["value"] = tools::json_rounded(m.value, 6);
      rows.push_back(std::move(row));
    }
    for (const Row& r : rows_) {
      tools::JsonRow row;
      row["db_poses"] = r.db_poses;
      row["k"] = r.k;
      row["impl"] = r.impl;
      tools::add_latency_us(row, r.p50_us, r.p99_us, r.max_us);
      row["recall"] = tools::json_measured(r.recall);  // null: no ground truth at this size
      row["leaves"] = tools::json_rounded(r.leaves, 6);
      row["full_distances"] = tools::json_rounded(r.full_distances, 6);
      rows.push_back(std::move(row));
    }
    std::ofstream out(path);
    out << tools::json_rows_text(rows);
    if (!out) throw std::runtime_error("cannot write " + path);
  }

 private:
  const Args& a_;
  std::vector<Row> rows_;
  std::vector<Metric> metrics_;
};

int run(const Args& a) {
  Bench bench(a);
  std::printf("sparsecap-blob-bench: %u queries, k in {", a.queries);
  for (const int k : a.ks) std::printf(" %d", k);
  std::printf(" }\n");
  if (!a.blob.empty()) {
    // An existing blob: queries are its own features plus noise.
    platform::Database db;
    BlobErrorDetail error;
    if (failed(db.open(a.blob.c_str(), {}, &error))) {
      char text[512];
      format_blob_error(error, text);
      std::fprintf(stderr, "sparsecap-blob-bench: %s: %s\n", a.blob.c_str(), text);
      return 1;
    }
    const BlobView& v = db.view();
    const std::uint32_t n = v.pose_count();
    bench.metric(n, "bytes_per_pose", static_cast<double>(v.bytes().size()) / n);
    if (!bench.open_metrics(n, a.blob)) return 1;
    const int dim = v.feature_dimension();
    std::mt19937_64 rng(12345);
    std::normal_distribution<float> gauss(0.0f, 1.0f);
    std::uniform_int_distribution<std::uint32_t> pick(0, n - 1);
    const double sigma = a.query_noise * std::sqrt(static_cast<double>(v.info().total_variance) / dim);
    std::vector<float> queries(static_cast<std::size_t>(a.queries) * static_cast<std::size_t>(dim));
    for (std::uint32_t i = 0; i < a.queries; ++i) {
      const float* row = v.feature_row(pick(rng));
      for (int j = 0; j < dim; ++j)
        queries[i * static_cast<std::size_t>(dim) + static_cast<std::size_t>(j)] =
            row[j] + static_cast<float>(sigma) * gauss(rng);
    }
    std::vector<float> features(static_cast<std::size_t>(n) * static_cast<std::size_t>(dim));
    for (std::uint32_t p = 0; p < n; ++p) {
      const float* row = v.feature_row(v.inverse_permutation()[p]);
      std::copy(row, row + dim, features.begin() + static_cast<std::ptrdiff_t>(p) * dim);
    }
    bench.queries(v, queries, &features);
  }
  for (const std::uint32_t n : a.sizes) {
    if (!a.blob.empty()) break;
    tools::SyntheticDatabaseOptions o;
    o.pose_count = n;
    o.isotropic = a.isotropic;
    std::printf("synthetic database: %u poses%s\n", n, a.isotropic ? " (isotropic)" : "");
    tools::BlobContents contents = tools::make_synthetic_database(o);
    tools::BlobBuildOptions build;
    build.leaf_size = a.leaf_size;
    build.pca_dimension = a.pca_dimension;
    tools::BlobBuildReport report;
    const std::string path =
        (std::filesystem::path(a.work_dir) / ("sparsecap-bench-" + std::to_string(n) + ".blob")).string();
    const auto t = Clock::now();
    {
      const tools::BlobBytes bytes = tools::build_blob(contents, build, &report);
      tools::write_blob_file(path, bytes);
    }
    bench.metric(n, "bake_s", us_since(t) / 1e6);
    std::printf("  (PCA %.2f s, tree %.2f s, sections %.2f s; d = %d, %.1f%% variance, %u nodes, depth %u)\n",
                report.seconds_pca, report.seconds_tree, report.seconds_write, report.pca_dimension,
                100.0 * report.explained_variance, report.node_count, report.tree_depth);
    bench.metric(n, "bytes_per_pose", report.bytes_per_pose);
    if (!bench.open_metrics(n, path)) return 1;
    platform::Database db;
    if (failed(db.open(path.c_str()))) return 1;
    const std::vector<float> queries = tools::make_synthetic_queries(o, contents, a.queries, 777);
    std::vector<float> features = std::move(contents.features);
    contents = {};
    bench.queries(db.view(), queries, &features);
    db.close();
    std::filesystem::remove(path);
  }
  if (!a.json.empty()) bench.write_json(a.json);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  CLI::App app{"sparsecap-blob-bench: bake, open and kNN benchmarks of the motion database blob"};
  app.add_option("--sizes", a.sizes, "Synthetic database sizes, comma-separated")->delimiter(',');
  app.add_option("--blob", a.blob, "Benchmark an existing blob instead (queries: its features plus noise)");
  app.add_option("--k", a.ks, "Neighbour counts, comma-separated")->delimiter(',');
  app.add_option("--leaves", a.leaves, "Leaf budgets of the approximate search, comma-separated")->delimiter(',');
  app.add_option("--eps", a.epsilon, "Approximation bound of the approximate search");
  app.add_option("--queries", a.queries, "Queries per measurement")->check(CLI::PositiveNumber);
  app.add_option("--query-noise", a.query_noise, "--blob: noise norm relative to the features' RMS spread");
  app.add_flag("--isotropic", a.isotropic, "Synthetic: i.i.d. Gaussian features (worst case)");
  app.add_option("--leaf-size", a.leaf_size, "Builder leaf size");
  app.add_option("--pca-dim", a.pca_dimension, "Builder PCA dimension (0: by explained variance)");
  app.add_flag("--no-brute", a.no_brute, "Skip the brute-force scan");
  app.add_flag("--no-nanoflann", a.no_nanoflann, "Skip nanoflann on the full-dimension points");
  app.add_option("--json", a.json, "Write the results as a JSON list of rows");
  app.add_option("--work-dir", a.work_dir, "Where synthetic blobs are written (and removed)");
  CLI11_PARSE(app, argc, argv);
  try {
    return run(a);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sparsecap-blob-bench: %s\n", e.what());
    return 1;
  }
}
