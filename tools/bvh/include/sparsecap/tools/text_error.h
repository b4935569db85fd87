// The error the host-side text readers and writers report (BVH, clips.tsv): the board's
// TextError (platform/text_error.h), under the tools' namespace.
#pragma once

#include "sparsecap/platform/text_error.h"

namespace sparsecap::tools {

using platform::TextError;

}  // namespace sparsecap::tools
