// Which sensors of a blob's set a setup of the accuracy benchmark wears.
#pragma once

#include <cstdint>

#include "sparsecap/core/sensor_set.h"

namespace sparsecap::eval {

/// A sensor setup: which sensors of the blob's set are worn.
struct SensorSetup {
  int count = 5;
  std::uint32_t mask = 0x1f;
};

/// The paper's setups within a sensor set: 5 = every sensor up to five, 3 = pelvis + hands,
/// 1 = right hand (with the pelvis kept for the heading: a lone hand tracker cannot place the
/// body; documented in docs/results.md). Fails (empty) when the set lacks the sensors.
SensorSetup sensor_setup(const SensorSet& set, int count);

}  // namespace sparsecap::eval
