#include "sparsecap/core/sensor_set.h"

#include <algorithm>

namespace sparsecap {

Result SensorSet::add(std::string_view name, JointIndex joint) {
  if (count >= kMaxSensors || name.size() > static_cast<std::size_t>(kMaxSensorNameLength)) {
    return Result::capacity_exceeded;
  }
  if (name.empty() || joint < 0 || find(name) >= 0) return Result::invalid_argument;
  SensorSlot& slot = sensors[static_cast<std::size_t>(count)];
  slot.name.fill('\0');
  std::copy(name.begin(), name.end(), slot.name.begin());
  slot.joint = joint;
  ++count;
  return Result::ok;
}

int SensorSet::find(std::string_view name) const {
  for (int i = 0; i < count; ++i) {
    if (sensors[static_cast<std::size_t>(i)].name_view() == name) return i;
  }
  return -1;
}

int SensorSet::feature_dimension() const {
  int per_sensor = 0;
  for (int t = 0; t < kFeatureTermCount; ++t) {
    const auto term = static_cast<FeatureTerm>(t);
    if (weights[term] > 0.0f) per_sensor += feature_term_width(term);
  }
  return per_sensor * count;
}

}  // namespace sparsecap
