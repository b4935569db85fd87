// Shared main of every suite: a suite built with SPARSECAP_TEST_NEEDS_SHARED exits 77 (ctest:
// skipped) with a message when the shared motion capture folder is absent.
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "test_support.h"

namespace sparsecap::test {

std::filesystem::path shared_dir() {
  const char* given = std::getenv("SPARSECAP_TEST_SHARED_DIR");
  return std::filesystem::path(given != nullptr ? given : SPARSECAP_SHARED_DIR);
}
std::filesystem::path mocap_dir() { return shared_dir() / "mocap"; }
bool have_shared_mocap() { return std::filesystem::exists(mocap_dir() / "clips.tsv"); }

}  // namespace sparsecap::test

int main(int argc, char** argv) {
  if (sparsecap::test::suite_needs_shared() && !sparsecap::test::have_shared_mocap()) {
    std::fprintf(stderr, "SKIPPED: %s not found; this suite needs the shared CMU motion capture\n",
                 sparsecap::test::mocap_dir().c_str());
    return 77;
  }
  doctest::Context context(argc, argv);
  return context.run();
}
