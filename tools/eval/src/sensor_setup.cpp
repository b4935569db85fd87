#include "sparsecap/eval/sensor_setup.h"

#include <initializer_list>

namespace sparsecap::eval {

SensorSetup sensor_setup(const SensorSet& set, int count) {
  SensorSetup setup;
  setup.count = count;
  setup.mask = 0;
  // All named sensors, or 0 when the set lacks one.
  const auto all_of = [&](std::initializer_list<const char*> names) {
    std::uint32_t mask = 0;
    for (const char* name : names) {
      const int i = set.find(name);
      if (i < 0) return 0u;
      mask |= 1u << i;
    }
    return mask;
  };
  if (count == 1) {
    // The right hand alone: a blob baked with --sensors rhand (the body is placed from it).
    setup.mask = set.count >= 1 && set.sensors[0].name_view() == "rhand" ? 1u : 0u;
  } else if (count == 2) {
    setup.mask = all_of({"pelvis", "rhand"});
  } else if (count == 3) {
    setup.mask = all_of({"pelvis", "lhand", "rhand"});
  } else if (count == 4) {
    setup.mask = all_of({"pelvis", "lhand", "rhand", "head"});  // the upper body with a head tracker
  } else if (count <= set.count) {
    setup.mask = (1u << count) - 1u;  // the blob's first sensors (5: pelvis, hands, ankles)
  }
  return setup;
}

}  // namespace sparsecap::eval
