// Opening a database allocates nothing, and neither do 10k queries on it (kNN, brute force,
// poses, standardisation) nor closing it: every heap allocation of the process, malloc and
// operator new alike, is counted by the suites' shared counter (counting_allocator.h) around
// the open and around the queries, and Eigen's own allocations assert (EIGEN_RUNTIME_NO_MALLOC
// with malloc disallowed) meanwhile. Single-threaded, no doctest assertion inside; the counter
// is shown to see an operator new and a malloc.
#define EIGEN_RUNTIME_NO_MALLOC
#include <doctest/doctest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "counting_allocator.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/synthetic_database.h"

using namespace sparsecap;

TEST_CASE("opening a database and 10k queries allocate nothing") {
  tools::SyntheticDatabaseOptions o;
  o.pose_count = 20000;
  o.joint_count = 20;
  o.animated_joint_count = 12;
  const tools::BlobContents contents = tools::make_synthetic_database(o);
  const std::vector<float> queries = tools::make_synthetic_queries(o, contents, 100, 99);
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("sparsecap-test-alloc-" + std::to_string(::getpid()) + ".blob");
  {
    const tools::BlobBytes bytes = tools::build_blob(contents);
    tools::write_blob_file(path.string(), bytes);
  }
  const int dim = contents.feature_dimension();
  const std::size_t query_count = queries.size() / static_cast<std::size_t>(dim);
  // Everything the loop uses is created before counting starts.
  platform::Database db;
  std::array<Neighbour, kMaxNeighbours> out;
  std::array<float, kMaxFeatureDimension> standardised;
  Pose pose;
  long checksum = 0;

  const std::string path_text = path.string();
  Eigen::internal::set_is_malloc_allowed(false);
  test::start_counting_allocations();
  const Result opened = db.open(path_text.c_str());
  const long open_allocations = test::stop_counting_allocations();
  // The doctest assertion runs outside the counted sections, and so do the FAIL()s below,
  // which run only on a failure (the test has failed then anyway).
  REQUIRE(opened == Result::ok);
  test::start_counting_allocations();
  for (int i = 0; i < 10000; ++i) {
    const std::span<const float> q(
        queries.data() + (static_cast<std::size_t>(i) % query_count) * static_cast<std::size_t>(dim),
        static_cast<std::size_t>(dim));
    KnnSearchJob job;
    job.blob = &db.view();
    job.query = q;
    job.k = 1 + i % kMaxNeighbours;
    job.max_leaves = i % 3 == 0 ? 0u : static_cast<std::uint32_t>(16 << (i % 4));
    job.epsilon = i % 5 == 0 ? 0.1f : 0.0f;
    job.out_neighbours = out;
    if (job.run() != Result::ok) FAIL("query failed");
    checksum += out[0].pose;
    if (i % 500 == 0) {
      BruteForceKnnJob brute;
      brute.blob = &db.view();
      brute.query = q;
      brute.k = 8;
      brute.out_neighbours = out;
      if (brute.run() != Result::ok) FAIL("brute force failed");
    }
    // What the reconstruction does with the neighbours: poses, neighbouring frames, a raw query.
    if (db.view().load_pose(out[0].pose, &pose) != Result::ok) FAIL("load_pose failed");
    std::uint32_t next = 0;
    (void)db.view().pose_in_same_clip(out[0].pose, 1, &next);
    if (db.view().standardise(q, std::span<float>(standardised).first(static_cast<std::size_t>(dim))) != Result::ok) {
      FAIL("standardise failed");
    }
  }
  db.close();
  const long query_allocations = test::stop_counting_allocations();
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(open_allocations == 0);
  CHECK(query_allocations == 0);
  CHECK(checksum > 0);
  // The counter does count: an operator new and a malloc while counting are seen.
  CHECK(test::count_probe_allocations() == 2);
  std::filesystem::remove(path);
}
