// kNN on the mapped blob against brute force and against nanoflann on the same full-dimension
// points, for k = 1..32, on structured (low intrinsic dimension) and isotropic synthetic data;
// recall of the approximate search; BlobView accessors against the builder's input.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <vector>

#include "blob_test_support.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/nanoflann_points.h"
#include "sparsecap/tools/synthetic_database.h"

namespace {

using namespace sparsecap;

using FullTree = tools::NanoflannTree;

/// A built and verified blob with its contents and queries.
struct Fixture {
  tools::SyntheticDatabaseOptions options;
  tools::BlobContents contents;
  tools::BlobBytes bytes;
  BlobView view;
  std::vector<float> queries;  // count x D
  int dim = 0;

  Fixture(const tools::SyntheticDatabaseOptions& o, std::uint32_t held_out_queries, std::uint32_t database_queries)
      : options(o), contents(tools::make_synthetic_database(o)) {
    bytes = tools::build_blob(contents);
    BlobErrorDetail error;
    REQUIRE(verify_blob({bytes.data(), bytes.size()}, BlobVerifyLevel::kFull, &view, &error) == Result::ok);
    dim = contents.feature_dimension();
    queries = tools::make_synthetic_queries(o, contents, held_out_queries, 4242);
    // Database poses themselves, and slightly moved: exact duplicates and near ties.
    for (std::uint32_t i = 0; i < database_queries; ++i) {
      const std::size_t pose = (std::size_t{i} * 7919u) % contents.pose_count();
      for (int j = 0; j < dim; ++j) {
        const float f = contents.features[pose * static_cast<std::size_t>(dim) + static_cast<std::size_t>(j)];
        queries.push_back(i % 2 == 0 ? f : f + 0.01f * static_cast<float>((j * 37 + static_cast<int>(i)) % 11 - 5));
      }
    }
  }
  std::size_t query_count() const { return queries.size() / static_cast<std::size_t>(dim); }
  std::span<const float> query(std::size_t i) const {
    return {queries.data() + i * static_cast<std::size_t>(dim), static_cast<std::size_t>(dim)};
  }
};

std::vector<Neighbour> brute(const BlobView& v, std::span<const float> q, int k) {
  std::vector<Neighbour> out(static_cast<std::size_t>(k));
  REQUIRE(test::brute_force_neighbours(v, q, out) == Result::ok);
  return out;
}

std::vector<Neighbour> search(const BlobView& v, std::span<const float> q, int k, std::uint32_t max_leaves = 0,
                              float epsilon = 0.0f, KnnStats* stats = nullptr) {
  std::vector<Neighbour> out(static_cast<std::size_t>(k));
  REQUIRE(test::tree_neighbours(v, q, out, max_leaves, epsilon, stats) == Result::ok);
  return out;
}

/// Exact search == brute force for every k (same poses, bit-identical distances), and
/// nanoflann on the full-dimension points agrees up to ties.
void check_exact(const Fixture& f) {
  const auto cloud = tools::NanoflannPoints::packed(f.contents.features, static_cast<std::size_t>(f.dim));
  FullTree tree(f.dim, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  std::size_t nanoflann_exact_sets = 0, checked = 0;
  for (std::size_t i = 0; i < f.query_count(); ++i) {
    const std::span<const float> q = f.query(i);
    const std::vector<Neighbour> truth = brute(f.view, q, kMaxNeighbours);
    // Brute-force results are sorted by (distance, pose).
    for (int j = 1; j < kMaxNeighbours; ++j) {
      const Neighbour& a = truth[static_cast<std::size_t>(j - 1)];
      const Neighbour& b = truth[static_cast<std::size_t>(j)];
      REQUIRE((a.distance_sq < b.distance_sq || (a.distance_sq == b.distance_sq && a.pose < b.pose)));
    }
    for (int k = 1; k <= kMaxNeighbours; ++k) {
      const std::vector<Neighbour> got = search(f.view, q, k);
      for (int j = 0; j < k; ++j) {
        const auto s = static_cast<std::size_t>(j);
        if (got[s].pose != truth[s].pose || got[s].distance_sq != truth[s].distance_sq) {
          FAIL("query " << i << " k " << k << " rank " << j << ": tree " << got[s].pose << " (" << got[s].distance_sq
                        << ") brute " << truth[s].pose << " (" << truth[s].distance_sq << ")");
        }
      }
    }
    // nanoflann sums the squares in another order: compare distances with a tolerance, and the
    // index sets except where distances tie within it.
    std::vector<std::uint32_t> index(kMaxNeighbours);
    std::vector<float> dist(kMaxNeighbours);
    REQUIRE(tree.knnSearch(q.data(), kMaxNeighbours, index.data(), dist.data()) ==
            static_cast<std::size_t>(kMaxNeighbours));
    for (int k = 1; k <= kMaxNeighbours; ++k) {
      const float kth = truth[static_cast<std::size_t>(k - 1)].distance_sq;
      const float tolerance = 1e-5f * std::max(kth, 1e-6f);
      CHECK(std::fabs(dist[static_cast<std::size_t>(k - 1)] - kth) <= tolerance);
      bool same = true;
      for (int j = 0; j < k; ++j) {
        const std::uint32_t p = index[static_cast<std::size_t>(j)];
        const bool in_truth =
            std::any_of(truth.begin(), truth.begin() + k, [p](const Neighbour& n) { return n.pose == p; });
        if (!in_truth) {
          same = false;
          CHECK(std::fabs(dist[static_cast<std::size_t>(j)] - kth) <= tolerance);  // a tie at the k-th distance
        }
      }
      nanoflann_exact_sets += same ? 1 : 0;
      ++checked;
    }
  }
  MESSAGE("nanoflann gave the identical index set in " << nanoflann_exact_sets << " of " << checked
                                                       << " (k, query) pairs");
  CHECK(nanoflann_exact_sets * 100 >= checked * 95);
}

double recall(const Fixture& f, int k, std::uint32_t max_leaves, double* mean_leaves) {
  double hits = 0, leaves = 0;
  for (std::size_t i = 0; i < f.query_count(); ++i) {
    const std::vector<Neighbour> truth = brute(f.view, f.query(i), k);
    KnnStats stats;
    const std::vector<Neighbour> got = search(f.view, f.query(i), k, max_leaves, 0.0f, &stats);
    leaves += stats.leaves_visited;
    for (const Neighbour& n : got) {
      hits += std::any_of(truth.begin(), truth.end(), [&](const Neighbour& t) { return t.pose == n.pose; }) ? 1 : 0;
    }
  }
  *mean_leaves = leaves / static_cast<double>(f.query_count());
  return hits / (static_cast<double>(k) * static_cast<double>(f.query_count()));
}

tools::SyntheticDatabaseOptions structured_options() {
  tools::SyntheticDatabaseOptions o;
  o.pose_count = 20000;
  o.clip_length = 1000;
  o.joint_count = 12;
  o.animated_joint_count = 8;
  return o;
}

}  // namespace

TEST_CASE("exact kNN on the mapped blob equals brute force and nanoflann: structured data, k = 1..32") {
  const Fixture f(structured_options(), 60, 30);
  CHECK(f.dim == 60);
  CHECK(f.view.pca_dimension() < f.dim);
  check_exact(f);
}

TEST_CASE("exact kNN on the mapped blob equals brute force and nanoflann: isotropic data, k = 1..32") {
  tools::SyntheticDatabaseOptions o = structured_options();
  o.pose_count = 4000;
  o.isotropic = true;
  const Fixture f(o, 20, 10);
  check_exact(f);
}

TEST_CASE("exact kNN with one pose, tiny leaves and k above the pose count") {
  tools::SyntheticDatabaseOptions o = structured_options();
  o.pose_count = 5;
  o.clip_length = 2;
  const tools::BlobContents contents = tools::make_synthetic_database(o);
  for (const int leaf_size : {1, 2, 256}) {
    tools::BlobBuildOptions build;
    build.leaf_size = leaf_size;
    const tools::BlobBytes bytes = tools::build_blob(contents, build);
    BlobView v;
    REQUIRE(verify_blob({bytes.data(), bytes.size()}, BlobVerifyLevel::kFull, &v) == Result::ok);
    std::vector<Neighbour> out(8);
    int count = -1;
    KnnSearchJob job;
    job.blob = &v;
    job.query = {contents.features.data(), static_cast<std::size_t>(contents.feature_dimension())};
    job.k = 8;
    job.out_neighbours = out;
    job.out_count = &count;
    REQUIRE(job.run() == Result::ok);
    CHECK(count == 5);
    CHECK(out[0].pose == 0);
    CHECK(out[0].distance_sq == 0.0f);
    CHECK(out[5].pose == kNoPose);
    CHECK(std::isinf(out[7].distance_sq));
  }
}

TEST_CASE("approximate kNN: recall grows with the leaf budget; the epsilon bound holds") {
  const Fixture f(structured_options(), 60, 0);
  double previous = 0.0;
  for (const std::uint32_t budget : {8u, 32u, 128u}) {
    double leaves = 0;
    const double r = recall(f, 8, budget, &leaves);
    MESSAGE("recall@8 with " << budget << " leaves: " << r << " (" << leaves << " leaves visited on average)");
    CHECK(leaves <= budget);
    CHECK(r >= previous - 0.02);
    previous = r;
  }
  CHECK(previous >= 0.9);
  // Depth-first with epsilon: the i-th distance is within (1 + eps)^2 of the true i-th.
  const float eps = 0.5f;
  for (std::size_t i = 0; i < f.query_count(); ++i) {
    const std::vector<Neighbour> truth = brute(f.view, f.query(i), 8);
    const std::vector<Neighbour> got = search(f.view, f.query(i), 8, 0, eps);
    for (std::size_t j = 0; j < 8; ++j) {
      CHECK(got[j].distance_sq <= truth[j].distance_sq * (1 + eps) * (1 + eps) * 1.0001f);
      CHECK(got[j].distance_sq >= truth[j].distance_sq);
    }
  }
}

TEST_CASE("kNN jobs validate their inputs") {
  tools::SyntheticDatabaseOptions o = structured_options();
  o.pose_count = 500;
  const Fixture f(o, 1, 0);
  std::vector<Neighbour> out(40);
  KnnSearchJob job;
  job.blob = &f.view;
  job.query = f.query(0);
  job.out_neighbours = out;
  CHECK(job.validate());
  job.k = 0;
  CHECK_FALSE(job.validate());
  job.k = kMaxNeighbours + 1;
  CHECK(job.run() == Result::invalid_argument);
  job.k = 8;
  job.out_neighbours = std::span<Neighbour>(out.data(), 7);
  CHECK_FALSE(job.validate());
  job.out_neighbours = out;
  job.query = f.query(0).first(static_cast<std::size_t>(f.dim - 1));
  CHECK_FALSE(job.validate());
  job.query = f.query(0);
  job.epsilon = -1.0f;
  CHECK_FALSE(job.validate());
  job.epsilon = 0.0f;
  BlobView empty;
  job.blob = &empty;
  CHECK(job.run() == Result::invalid_argument);
  BruteForceKnnJob bf;
  CHECK(bf.run() == Result::invalid_argument);
  // A NaN in the query matches nothing, in every mode.
  std::vector<float> nan_query(f.query(0).begin(), f.query(0).end());
  nan_query[3] = std::numeric_limits<float>::quiet_NaN();
  for (const std::uint32_t budget : {0u, 16u}) {
    int count = -1;
    KnnSearchJob q;
    q.blob = &f.view;
    q.query = nan_query;
    q.max_leaves = budget;
    q.out_neighbours = out;
    q.out_count = &count;
    CHECK(q.run() == Result::ok);
    CHECK(count == 0);
    CHECK(out[0].pose == kNoPose);
  }
  int count = -1;
  bf.blob = &f.view;
  bf.query = nan_query;
  bf.out_neighbours = out;
  bf.out_count = &count;
  CHECK(bf.run() == Result::ok);
  CHECK(count == 0);
}

TEST_CASE("BlobView gives back what the builder was given") {
  tools::SyntheticDatabaseOptions o = structured_options();
  o.pose_count = 3000;
  o.clip_length = 700;
  const Fixture f(o, 1, 0);
  const BlobView& v = f.view;
  const tools::BlobContents& c = f.contents;
  CHECK(v.pose_count() == 3000);
  CHECK(v.joint_count() == 12);
  CHECK(v.info().animated_joint_count == 8);
  CHECK(v.pose_record_size() == 12 + 16 * 8);
  Skeleton skeleton;
  REQUIRE(v.load_skeleton(&skeleton) == Result::ok);
  CHECK(skeleton.same_structure(c.skeleton));
  SensorSet sensors;
  REQUIRE(v.load_sensor_set(&sensors) == Result::ok);
  CHECK(sensors.count == c.sensor_set.count);
  CHECK(sensors.feature_dimension() == v.feature_dimension());
  for (int s = 0; s < sensors.count; ++s) {
    CHECK(sensors.sensors[static_cast<std::size_t>(s)].name_view() ==
          c.sensor_set.sensors[static_cast<std::size_t>(s)].name_view());
    CHECK(sensors.sensors[static_cast<std::size_t>(s)].joint ==
          c.sensor_set.sensors[static_cast<std::size_t>(s)].joint);
  }
  for (const std::uint32_t pose : {0u, 1u, 699u, 700u, 2999u}) {
    Pose p;
    REQUIRE(v.load_pose(pose, &p) == Result::ok);
    CHECK(p.joint_count == 12);
    CHECK((p.local_translations[0] - c.root_translations[pose]).norm() == 0.0f);
    for (int j = 0; j < 12; ++j) {
      const Quat& expected = c.rotations[pose * 12 + static_cast<std::size_t>(j)];
      CHECK(rotation_angle_between(p.local_rotations[static_cast<std::size_t>(j)], expected) < 1e-3f);
      if (j > 0)
        CHECK((p.local_translations[static_cast<std::size_t>(j)] - c.skeleton.rest_offset(static_cast<JointIndex>(j)))
                  .norm() == 0.0f);
    }
    // The feature row of the pose is the builder's input row.
    const float* row = v.feature_row(v.inverse_permutation()[pose]);
    for (int j = 0; j < v.feature_dimension(); ++j)
      CHECK(row[j] == c.features[pose * 60 + static_cast<std::size_t>(j)]);
  }
  Pose p;
  CHECK(v.load_pose(3000, &p) == Result::invalid_argument);
  CHECK(v.load_pose(0, nullptr) == Result::invalid_argument);
  REQUIRE(v.has_calibration_pose());
  REQUIRE(v.load_calibration_pose(&p) == Result::ok);
  CHECK(rotation_angle_between(p.local_rotations[1], c.calibration_pose->local_rotations[1]) < 1e-4f);
  // Clips and neighbouring frames.
  REQUIRE(v.clips().size() == 5);
  CHECK(v.clips()[4].first_pose == 2800);
  CHECK(v.clips()[4].pose_count == 200);
  CHECK(std::string_view(v.clips()[1].name.data()) == "synthetic/clip_0001");
  CHECK(v.clip_of_pose(0) == 0);
  CHECK(v.clip_of_pose(699) == 0);
  CHECK(v.clip_of_pose(700) == 1);
  CHECK(v.clip_of_pose(2999) == 4);
  CHECK(v.clip_of_pose(3000) == -1);
  std::uint32_t other = 0;
  CHECK(v.pose_in_same_clip(700, -1, &other) == Result::not_found);
  CHECK(v.pose_in_same_clip(700, 1, &other) == Result::ok);
  CHECK(other == 701);
  CHECK(v.pose_in_same_clip(1399, 1, &other) == Result::not_found);
  CHECK(v.pose_in_same_clip(1399, -699, &other) == Result::ok);
  CHECK(other == 700);
  // Standardisation.
  std::vector<float> raw(60), standard(60);
  for (int j = 0; j < 60; ++j)
    raw[static_cast<std::size_t>(j)] = c.normalisation_mean[static_cast<std::size_t>(j)] + 1.0f;
  REQUIRE(v.standardise(raw, standard) == Result::ok);
  for (int j = 0; j < 60; ++j)
    CHECK(standard[static_cast<std::size_t>(j)] == doctest::Approx(c.normalisation_scale[static_cast<std::size_t>(j)]));
  CHECK(v.standardise(std::span<const float>(raw).first(59), standard) == Result::invalid_argument);
  CHECK(v.find_section(blob::SectionId::kFeatures) != nullptr);
  CHECK(v.unknown_section_count() == 0);
}

namespace {

/// The reconstructor's former inline masked scan (before the mask moved into BruteForceKnnJob),
/// kept as the reference: tree positions in order, insertion after equal distances, so ties
/// keep the scan's order.
std::vector<Neighbour> inline_masked_scan(const BlobView& v, std::span<const float> q, int k,
                                          std::span<const std::uint16_t> dims) {
  std::vector<Neighbour> out(static_cast<std::size_t>(k));
  int count = 0;
  for (std::uint32_t pos = 0; pos < v.pose_count(); ++pos) {
    const float* row = v.feature_row(pos);
    float dist = 0.0f;
    for (const std::uint16_t d : dims) {
      const float diff = row[d] - q[d];
      dist += diff * diff;
    }
    if (count == k && dist >= out[static_cast<std::size_t>(k - 1)].distance_sq) continue;
    int at = count < k ? count++ : k - 1;
    while (at > 0 && out[static_cast<std::size_t>(at - 1)].distance_sq > dist) {
      out[static_cast<std::size_t>(at)] = out[static_cast<std::size_t>(at - 1)];
      --at;
    }
    out[static_cast<std::size_t>(at)] = {v.permutation()[pos], dist};
  }
  return out;
}

std::vector<Neighbour> masked(const BlobView& v, std::span<const float> q, int k, std::span<const std::uint16_t> dims,
                              int* out_count = nullptr) {
  std::vector<Neighbour> out(static_cast<std::size_t>(k));
  BruteForceKnnJob job{&v, q, k, out, out_count, dims};
  REQUIRE(job.validate());
  REQUIRE(job.run() == Result::ok);
  return out;
}

/// The dimensions of every sensor but `lost` (the reconstructor's mask when one sensor is lost):
/// the features are term after term, each with every sensor's components.
std::vector<std::uint16_t> dims_without_sensor(const SensorSet& set, int lost) {
  std::vector<std::uint16_t> dims;
  int d = 0;
  for (int t = 0; t < kFeatureTermCount; ++t) {
    const auto term = static_cast<FeatureTerm>(t);
    if (!(set.weights[term] > 0.0f)) continue;
    for (int sensor = 0; sensor < set.count; ++sensor) {
      for (int c = 0; c < feature_term_width(term); ++c, ++d) {
        if (sensor != lost) dims.push_back(static_cast<std::uint16_t>(d));
      }
    }
  }
  REQUIRE(d == set.feature_dimension());
  return dims;
}

void require_sorted(const std::vector<Neighbour>& got) {
  for (std::size_t j = 1; j < got.size(); ++j) {
    const Neighbour& a = got[j - 1];
    const Neighbour& b = got[j];
    REQUIRE((a.distance_sq < b.distance_sq || (a.distance_sq == b.distance_sq && a.pose < b.pose)));
  }
}

}  // namespace

TEST_CASE("masked brute force: the inline scan's neighbours, (distance, pose) order, masked numbers never read") {
  tools::SyntheticDatabaseOptions o = structured_options();
  o.pose_count = 4000;
  o.clip_length = 800;
  const Fixture f(o, 20, 20);
  const int sensors = f.contents.sensor_set.count;
  std::size_t compared = 0;
  for (int lost = 0; lost < sensors; ++lost) {
    const std::vector<std::uint16_t> dims = dims_without_sensor(f.contents.sensor_set, lost);
    REQUIRE(dims.size() < static_cast<std::size_t>(f.dim));
    for (std::size_t i = 0; i < f.query_count(); ++i) {
      for (const int k : {1, 8, kMaxNeighbours}) {
        const std::vector<Neighbour> reference = inline_masked_scan(f.view, f.query(i), k, dims);
        int count = -1;
        const std::vector<Neighbour> got = masked(f.view, f.query(i), k, dims, &count);
        CHECK(count == k);
        require_sorted(got);
        // Same neighbours and distances; only ties may be ordered differently (by pose here, by
        // tree position there). Bit-identical on x86-64; on aarch64 the compiler may contract
        // the two loops' a*b+c into fused multiply-adds differently, hence a relative 1e-5.
        const auto near = [](float a, float b) { return std::abs(a - b) <= 1e-5f * std::max(1.0f, std::abs(b)); };
        for (std::size_t j = 0; j < got.size(); ++j) {
          REQUIRE(near(got[j].distance_sq, reference[j].distance_sq));
          const bool tied = (j > 0 && near(got[j - 1].distance_sq, got[j].distance_sq)) ||
                            (j + 1 < got.size() && near(got[j + 1].distance_sq, got[j].distance_sq));
          if (!tied) REQUIRE(got[j].pose == reference[j].pose);
          ++compared;
        }
      }
      // The query's numbers outside the mask are never read: NaN there changes nothing.
      std::vector<float> poisoned(f.query(i).begin(), f.query(i).end());
      std::size_t m = 0;
      for (int d = 0; d < f.dim; ++d) {
        if (m < dims.size() && dims[m] == d) {
          ++m;
        } else {
          poisoned[static_cast<std::size_t>(d)] = std::numeric_limits<float>::quiet_NaN();
        }
      }
      const std::vector<Neighbour> clean = masked(f.view, f.query(i), 8, dims);
      const std::vector<Neighbour> dirty = masked(f.view, poisoned, 8, dims);
      for (std::size_t j = 0; j < clean.size(); ++j) {
        CHECK(dirty[j].pose == clean[j].pose);
        CHECK(dirty[j].distance_sq == clean[j].distance_sq);
      }
    }
  }
  MESSAGE(compared << " masked neighbours compared with the inline scan");
}

TEST_CASE("masked brute force: masked-out database numbers never matter, and ties go to the lower pose") {
  tools::SyntheticDatabaseOptions o = structured_options();
  o.pose_count = 3000;
  o.clip_length = 600;
  tools::BlobContents contents = tools::make_synthetic_database(o);
  const int dim = contents.feature_dimension();
  const int sensors = contents.sensor_set.count;
  const std::vector<std::uint16_t> dims = dims_without_sensor(contents.sensor_set, sensors - 1);
  const auto row = [&](std::size_t pose) { return contents.features.data() + pose * static_cast<std::size_t>(dim); };
  // Ties: poses 2100, 1500 and 900 copy pose 300's live dimensions (their lost-sensor numbers
  // stay their own, so only the mask makes them tie).
  for (const std::size_t copy : {2100u, 1500u, 900u}) {
    for (const std::uint16_t d : dims) row(copy)[d] = row(300)[d];
  }
  const tools::BlobBytes bytes = tools::build_blob(contents);
  BlobView view;
  REQUIRE(verify_blob({bytes.data(), bytes.size()}, BlobVerifyLevel::kFull, &view) == Result::ok);
  // The same database with the lost sensor's numbers scrambled: another tree, same answers.
  tools::BlobContents scrambled = contents;
  for (std::size_t p = 0; p < scrambled.pose_count(); ++p) {
    std::size_t m = 0;
    for (int d = 0; d < dim; ++d) {
      if (m < dims.size() && dims[m] == d) {
        ++m;
        continue;
      }
      scrambled.features[p * static_cast<std::size_t>(dim) + static_cast<std::size_t>(d)] =
          static_cast<float>((p * 31 + static_cast<std::size_t>(d) * 17) % 13) - 6.0f;
    }
  }
  const tools::BlobBytes scrambled_bytes = tools::build_blob(scrambled);
  BlobView scrambled_view;
  REQUIRE(verify_blob({scrambled_bytes.data(), scrambled_bytes.size()}, BlobVerifyLevel::kFull, &scrambled_view) ==
          Result::ok);

  const std::span<const float> query{row(300), static_cast<std::size_t>(dim)};
  const std::vector<Neighbour> got = masked(view, query, 8, dims);
  require_sorted(got);
  // Four exact ties at distance 0, in pose order, whatever the tree order was.
  REQUIRE(got[0].distance_sq == 0.0f);
  CHECK(got[0].pose == 300);
  CHECK(got[1].pose == 900);
  CHECK(got[2].pose == 1500);
  CHECK(got[3].pose == 2100);
  CHECK(got[3].distance_sq == 0.0f);
  CHECK(got[4].distance_sq > 0.0f);
  // k below the tie count keeps the lowest poses.
  const std::vector<Neighbour> two = masked(view, query, 2, dims);
  CHECK(two[0].pose == 300);
  CHECK(two[1].pose == 900);
  // Unmasked, the ties are gone: the lost sensor's numbers tell the copies apart.
  const std::vector<Neighbour> full = brute(view, query, 4);
  CHECK(full[0].pose == 300);
  CHECK(full[1].distance_sq > 0.0f);

  const std::vector<Neighbour> other = masked(scrambled_view, query, kMaxNeighbours, dims);
  const std::vector<Neighbour> same = masked(view, query, kMaxNeighbours, dims);
  for (std::size_t j = 0; j < same.size(); ++j) {
    CHECK(other[j].pose == same[j].pose);
    CHECK(other[j].distance_sq == same[j].distance_sq);
  }
}

TEST_CASE("masked brute force validates its mask") {
  tools::SyntheticDatabaseOptions o = structured_options();
  o.pose_count = 500;
  o.clip_length = 500;
  const Fixture f(o, 1, 0);
  std::vector<Neighbour> out(4);
  const auto valid = [&](std::vector<std::uint16_t> dims) {
    BruteForceKnnJob job{&f.view, f.query(0), 4, out, nullptr, dims};
    return job.validate() && job.run() == Result::ok;
  };
  CHECK(valid({0, 1, 5}));
  CHECK(valid({static_cast<std::uint16_t>(f.dim - 1)}));
  CHECK_FALSE(valid({1, 0}));                                  // not increasing
  CHECK_FALSE(valid({2, 2}));                                  // repeated
  CHECK_FALSE(valid({0, static_cast<std::uint16_t>(f.dim)}));  // past the feature dimension
  // One masked dimension: the distance is that dimension's squared difference alone.
  const std::vector<std::uint16_t> one = {3};
  const std::vector<Neighbour> got = masked(f.view, f.query(0), 1, one);
  const float* row = f.view.feature_row(f.view.inverse_permutation()[got[0].pose]);
  const float diff = row[3] - f.query(0)[3];
  CHECK(got[0].distance_sq == diff * diff);
  CHECK(masked_feature_distance_sq(row, f.query(0).data(), one) == diff * diff);
}
