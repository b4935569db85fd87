// Helpers every suite may use.
#pragma once

#include <filesystem>

namespace sparsecap::test {

/// The shared folder (../shared beside the project, or SPARSECAP_SHARED_DIR at configure time);
/// the environment variable SPARSECAP_TEST_SHARED_DIR, when set, replaces it (a missing folder
/// there shows what the suites do on a machine without the data).
std::filesystem::path shared_dir();
/// shared_dir() / "mocap".
std::filesystem::path mocap_dir();
/// True when mocap_dir() holds clips.tsv.
bool have_shared_mocap();
/// True in suites built with NEEDS_SHARED (set per suite in tests/CMakeLists.txt).
bool suite_needs_shared();

}  // namespace sparsecap::test
