// The retargeting record of a blob (RTGT, docs/retargeting.md) as text: what
// `sparsecap-tool inspect` prints about how the bake fitted each source clip to the database
// skeleton.
#pragma once

#include <cstddef>
#include <string>

#include "sparsecap/core/blob.h"

namespace sparsecap::tools {

/// Lines (each ending in '\n') describing a verified blob's RTGT: a summary ("retargeting: K of
/// S source clips onto the database skeleton, scales LOW..HIGH, bone-length spread up to X %
/// (Y % after scaling)"), then one line per source, at most max_rows of them (0: all), each
/// with its scale and spread. "retargeting: none (...)" when the blob has no RTGT.
std::string describe_retargeting(const BlobView& view, std::size_t max_rows);

}  // namespace sparsecap::tools
