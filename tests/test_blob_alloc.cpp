// After a database is open, queries allocate nothing: every global operator new and delete of
// this program is replaced by a counting one, and Eigen's own allocations assert
// (EIGEN_RUNTIME_NO_MALLOC with malloc disallowed) while the queries run.
#define EIGEN_RUNTIME_NO_MALLOC
#include <doctest/doctest.h>

#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>
#include <string>
#include <vector>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/synthetic_database.h"

namespace {
std::atomic<long> g_allocations{0};

void* counted(std::size_t size, std::size_t alignment) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (size == 0) size = 1;
  void* p = alignment > alignof(std::max_align_t) ? std::aligned_alloc(alignment, (size + alignment - 1) / alignment * alignment)
                                                  : std::malloc(size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
}  // namespace

// Every replaceable allocation function (the nothrow ones too), counted.
void* operator new(std::size_t size) { return counted(size, 0); }
void* operator new[](std::size_t size) { return counted(size, 0); }
void* operator new(std::size_t size, std::align_val_t a) { return counted(size, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t size, std::align_val_t a) { return counted(size, static_cast<std::size_t>(a)); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return counted(size, 0);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return counted(size, 0);
  } catch (...) {
    return nullptr;
  }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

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
  const long before_open = g_allocations.load();
  Eigen::internal::set_is_malloc_allowed(false);
  const Result opened = db.open(path_text.c_str());
  const long after_open = g_allocations.load();
  REQUIRE(opened == Result::ok);
  for (int i = 0; i < 10000; ++i) {
    const std::span<const float> q(queries.data() + (static_cast<std::size_t>(i) % query_count) * static_cast<std::size_t>(dim),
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
  Eigen::internal::set_is_malloc_allowed(true);
  const long after_queries = g_allocations.load();
  CHECK(after_open - before_open == 0);
  CHECK(after_queries - after_open == 0);
  CHECK(checksum > 0);
  // The counter does count: a vector allocates.
  std::vector<int> v(10);
  CHECK(g_allocations.load() > after_queries);
  std::filesystem::remove(path);
}
