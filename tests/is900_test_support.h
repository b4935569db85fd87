// Invariants of the IS-900 parser that both the doctest suite and the fuzz target check.
#pragma once

#include <cmath>

#include "sparsecap/hal/is900_protocol.h"

namespace sparsecap::test {

/// True when the parser's counters satisfy the identities documented on Is900Counters.
inline bool is900_counters_consistent(const hal::Is900Parser& parser) {
  const hal::Is900Counters& c = parser.counters();
  const auto buffered = static_cast<std::uint64_t>(parser.buffered());
  return c.bytes_received == c.bytes_in_records + c.bytes_in_unknown_station_records + c.bytes_skipped + buffered &&
         c.bytes_skipped >= c.rejected_total() && c.resyncs <= c.bytes_skipped && parser.buffered() >= 0 &&
         parser.buffered() < hal::kIs900MaxRecordBytes;
}

/// True when a delivered data event is well formed: a configured station, its sensor, finite
/// values, a unit orientation, tracked exactly when the tracking status is not 0.
inline bool is900_data_event_sane(const hal::Is900DataEvent& e, const hal::Is900Config& config) {
  const int slot = hal::is900_station_slot(static_cast<std::uint8_t>(e.station));
  if (slot < 0 || hal::is900_station_id(slot) != e.station || !config.configured(slot)) return false;
  if (config.sensor_index(slot) != e.sensor_index || e.sensor_index < 0 || e.sensor_index >= kMaxSensors) return false;
  if (!e.sample.position.allFinite() || !e.sample.orientation.coeffs().allFinite()) return false;
  if (std::fabs(e.sample.orientation.norm() - 1.0f) > 1e-5f) return false;
  if (!std::isfinite(e.timestamp)) return false;
  return e.sample.tracked == !(e.has_tracking_status && e.tracking_status == 0);
}

}  // namespace sparsecap::test
