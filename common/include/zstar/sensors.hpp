// The number of sensor slots of a ZSTAR3 receiver, shared by every library (header only: the
// libraries stay independent of one another; see docs/architecture.md).
#pragma once

#include <cstddef>

namespace zstar {

/// Sensors a receiver can serve (indices 0..kMaxSensors-1), docs/receiver-protocol.md.
inline constexpr std::size_t kMaxSensors = 16;
/// The highest sensor index, for range checks on signed input.
inline constexpr int kMaxSensorIndex = static_cast<int>(kMaxSensors) - 1;

}  // namespace zstar
