// The daemon's two adapters between independent libraries: driver samples -> core samples, and
// core events -> protocol messages (STYLE: core, driver and proto never depend on each other).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "zstar/core/pipeline.hpp"
#include "zstar/core/types.hpp"
#include "zstar/driver/sample_decoder.hpp"
#include "zstar/proto/messages.hpp"
#include "zstar/sensors.hpp"

namespace zstar::daemon {

[[nodiscard]] core::RawSample to_core(const driver::Sample& sample) noexcept;
[[nodiscard]] core::GapEvent to_core(const driver::Gap& gap) noexcept;

/// The wire names of a stroke's reasons, in core::kConfidenceReasons order ("low_signal", ...).
[[nodiscard]] std::vector<std::string> reason_names(core::ReasonSet reasons);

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

/// Driver samples into a pipeline: adapts each sample, and restarts a sensor in the pipeline
/// when the driver starts a new epoch (a reconnect restarts the device clock and seq).
class PipelineFeeder final : public driver::SampleSink {
public:
    PipelineFeeder(core::Pipeline& pipeline, core::EventSink& sink)
        : pipeline_(pipeline)
        , sink_(sink) {}
    void on_sample(const driver::Sample& sample) override;
    void on_gap(const driver::Gap& gap) override { pipeline_.gap(to_core(gap), sink_); }

private:
    core::Pipeline& pipeline_;
    core::EventSink& sink_;
    std::array<std::uint32_t, kMaxSensors> epochs_{};
};

}  // namespace zstar::daemon
