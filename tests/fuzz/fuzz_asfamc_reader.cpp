// libFuzzer target: any bytes go to the ASF/AMC reader, split at the first zero byte into the ASF
// skeleton and the AMC motion (no zero byte: all of it is the ASF, the AMC empty). The reader must
// return a clip or an error and never crash. A clip it accepts must convert to a skeleton and
// poses in its units, and write and read back as BVH to the same clip.
//   build-fuzz/tests/fuzz_asfamc_reader -max_total_time=60 -dict=tests/fuzz/asfamc.dict $(mktemp -d)
//   tests/fuzz/corpus/asfamc
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "bvh_clip_checks.h"
#include "fuzz_support.h"
#include "sparsecap/tools/asf_amc.h"
#include "sparsecap/tools/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sparsecap;
  using namespace sparsecap::tools;
  using fuzz::require;
  const std::string_view input = fuzz::input_text(data, size);
  const std::size_t split = input.find('\0');
  const std::string_view asf = input.substr(0, split);
  const std::string_view amc = split == std::string_view::npos ? std::string_view() : input.substr(split + 1);
  AsfAmcReadOptions options;
  options.fps = size % 3 == 0 ? 0.0 : 30.0 * static_cast<double>(size % 3);
  const AsfAmcReadResult read = read_asf_amc(asf, amc, options);
  if (!read.ok()) {
    require(!read.error->message.empty() && read.error->line >= 0 && read.clip.joints.empty());
    return 0;
  }
  const BvhClip& clip = read.clip;
  require(!check_bvh_clip(clip).has_value());
  require(std::isfinite(read.metres_per_unit) && read.metres_per_unit > 0.0f);
  fuzz::require_clip_converts_and_round_trips(clip, read.metres_per_unit);
  return 0;
}
