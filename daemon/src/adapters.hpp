// The daemon's two adapters between independent libraries: driver samples -> core samples, and
// core events -> protocol messages (STYLE: core, driver and proto never depend on each other).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "zstar/core/types.hpp"
#include "zstar/driver/sample_decoder.hpp"
#include "zstar/proto/messages.hpp"

namespace zstar::daemon {

[[nodiscard]] core::RawSample to_core(const driver::Sample& sample) noexcept;
[[nodiscard]] core::GapEvent to_core(const driver::Gap& gap) noexcept;

/// Names of the ConfidenceReason bits, in bit order ("low_signal", "short_pre_rest", ...).
[[nodiscard]] std::vector<std::string> reason_names(std::uint32_t reasons);

struct EventSelection {
    bool samples = false;
    bool positions = false;
    bool stroke_starts = true;
    bool strokes = true;
    bool gaps = true;
    bool path = true;
};

/// The message for `event`, or nullopt if the selection leaves it out.
[[nodiscard]] std::optional<proto::Message> to_proto(const core::Event& event,
                                                     const EventSelection& selection);

}  // namespace zstar::daemon
