// libFuzzer target: any bytes go to the BVH reader, which must return a clip or an error and
// never crash. A clip it accepts must also convert to a skeleton and poses, and write and read
// back to the same clip.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "bvh_clip_checks.h"
#include "fuzz_support.h"
#include "sparsecap/tools/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sparsecap;
  using namespace sparsecap::tools;
  using fuzz::require;
  const std::string_view text = fuzz::input_text(data, size);
  BvhReadOptions options;
  options.trust_frame_lines = size % 2 == 1;  // both modes, picked by the input
  const BvhReadResult read = read_bvh(text, options);
  if (!read.ok()) {
    require(!read.error->message.empty() && read.error->line >= 0);
    return 0;
  }
  const BvhClip& clip = read.clip;
  require(clip.motion.size() ==
          static_cast<std::size_t>(clip.frame_count) * static_cast<std::size_t>(clip.channel_count()));

  fuzz::require_clip_converts_and_round_trips(clip, 0.01f);
  return 0;
}
