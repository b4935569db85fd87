// kNN on a blob baked from real motion capture (../shared/mocap, cmu-daz) against brute force
// and nanoflann, k = 1..32, for queries from a held-out clip and for database poses plus noise;
// recall of the budgeted search on real data.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "blob_test_support.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/tools/clip_manifest.h"
#include "sparsecap/tools/nanoflann_points.h"
#include "test_support.h"

using namespace sparsecap;

namespace {

using FullTree = tools::NanoflannTree;

tools::BlobBytes bake_clips(const std::vector<std::string>& includes, const std::vector<std::string>& excludes = {}) {
  const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
  REQUIRE(m.ok());
  return bake::bake_database(bake::select_sources(m.manifest, includes, excludes), bake::BakeOptions{});
}

BlobView verified(const tools::BlobBytes& bytes) {
  BlobView v;
  REQUIRE(verify_blob({bytes.data(), bytes.size()}, BlobVerifyLevel::kFull, &v) == Result::ok);
  return v;
}

}  // namespace

TEST_CASE("real cmu-daz blob: exact kNN == brute force == nanoflann for k = 1..32; budgeted recall") {
  const tools::BlobBytes db_bytes = bake_clips({"cmu-daz/014/*"}, {"cmu-daz/014/14_08.bvh"});
  const tools::BlobBytes held_bytes = bake_clips({"cmu-daz/014/14_08.bvh"});
  const BlobView db = verified(db_bytes);
  const BlobView held = verified(held_bytes);
  const int dim = db.feature_dimension();
  REQUIRE(held.feature_dimension() == dim);
  MESSAGE("database: " << db.pose_count() << " poses, D = " << dim << ", tree on d = " << db.pca_dimension() << " ("
                       << 100.0 * db.info().explained_variance << "% variance), depth " << db.info().tree_depth);

  // Queries: held-out poses mapped back to raw features and standardised for the database, and
  // database poses with noise.
  std::vector<float> queries;
  std::vector<float> raw(static_cast<std::size_t>(dim)), standard(static_cast<std::size_t>(dim));
  for (std::uint32_t i = 0; i < 40; ++i) {
    const std::uint32_t pose = (i * 97u) % held.pose_count();
    const float* f = held.feature_row(held.inverse_permutation()[pose]);
    for (int j = 0; j < dim; ++j) {
      const auto s = static_cast<std::size_t>(j);
      const float scale = held.normalisation_scale()[s];
      raw[s] = (scale > 0.0f ? f[j] / scale : 0.0f) + held.normalisation_mean()[s];
    }
    REQUIRE(db.standardise(raw, standard) == Result::ok);
    queries.insert(queries.end(), standard.begin(), standard.end());
  }
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.02f);
  for (std::uint32_t i = 0; i < 20; ++i) {
    const float* f = db.feature_row((i * 211u) % db.pose_count());
    for (int j = 0; j < dim; ++j) queries.push_back(f[j] + noise(rng));
  }

  // nanoflann on the same points, pose order.
  std::vector<float> points(static_cast<std::size_t>(db.pose_count()) * static_cast<std::size_t>(dim));
  for (std::uint32_t p = 0; p < db.pose_count(); ++p) {
    const float* f = db.feature_row(db.inverse_permutation()[p]);
    std::copy(f, f + dim, points.begin() + static_cast<std::ptrdiff_t>(p) * dim);
  }
  const auto cloud = tools::NanoflannPoints::packed(points, static_cast<std::size_t>(dim));
  FullTree tree(dim, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));

  const std::size_t count = queries.size() / static_cast<std::size_t>(dim);
  double hits = 0, hits_256 = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const std::span<const float> q(queries.data() + i * static_cast<std::size_t>(dim), static_cast<std::size_t>(dim));
    std::array<Neighbour, kMaxNeighbours> truth, got;
    REQUIRE(test::brute_force_neighbours(db, q, truth) == Result::ok);
    for (int k = 1; k <= kMaxNeighbours; ++k) {
      REQUIRE(test::tree_neighbours(db, q, std::span(got).first(static_cast<std::size_t>(k))) == Result::ok);
      for (int j = 0; j < k; ++j) {
        const auto s = static_cast<std::size_t>(j);
        REQUIRE(got[s].pose == truth[s].pose);
        REQUIRE(got[s].distance_sq == truth[s].distance_sq);
      }
    }
    std::array<std::uint32_t, kMaxNeighbours> index;
    std::array<float, kMaxNeighbours> dist;
    REQUIRE(tree.knnSearch(q.data(), kMaxNeighbours, index.data(), dist.data()) ==
            static_cast<std::size_t>(kMaxNeighbours));
    for (int j = 0; j < kMaxNeighbours; ++j) {
      const auto s = static_cast<std::size_t>(j);
      const float tolerance = 1e-5f * std::max(truth[s].distance_sq, 1e-6f);
      CHECK(std::fabs(dist[s] - truth[s].distance_sq) <= tolerance);
      if (index[s] != truth[s].pose) CHECK(std::fabs(dist[s] - truth[s].distance_sq) <= tolerance);  // a tie
    }
    for (const std::uint32_t budget : {64u, 256u}) {
      REQUIRE(test::tree_neighbours(db, q, std::span(got).first(8), budget) == Result::ok);
      for (int j = 0; j < 8; ++j) {
        const bool hit = std::any_of(truth.begin(), truth.begin() + 8, [&](const Neighbour& n) {
          return n.pose == got[static_cast<std::size_t>(j)].pose;
        });
        (budget == 64 ? hits : hits_256) += hit ? 1 : 0;
      }
    }
  }
  const double recall = hits / (8.0 * static_cast<double>(count));
  const double recall_256 = hits_256 / (8.0 * static_cast<double>(count));
  MESSAGE("recall@8 of the best-first search on real data: " << recall << " with 64 leaves, " << recall_256
                                                             << " with 256");
  CHECK(recall >= 0.75);
  CHECK(recall_256 >= 0.9);
}
