// libFuzzer target: any bytes go to the show config reader of `sparsecap run` (TOML,
// docs/run.md), which must return "" or one "FILE:LINE: message" (or "FILE: message") and never
// crash or let an exception out. A config it accepts must pass check_run_config once a db and
// a port are set (every range the daemon checks is checked while reading).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "fuzz_support.h"
#include "sparsecap/live/run_config.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sparsecap;
  using fuzz::require;
  const std::string_view text = fuzz::input_text(data, size);
  live::RunConfig config;
  const std::string error = live::parse_run_config(text, "show.toml", &config);
  if (!error.empty()) {
    require(error.rfind("show.toml:", 0) == 0);
    return 0;
  }
  if (config.db.empty()) config.db = "db.blob";
  if (config.port.empty()) config.port = "/dev/ttyUSB0";
  require(live::check_run_config(config).empty());
  require(config.vmc_bones.size() == config.vmc_bone_sources.size());
  return 0;
}
