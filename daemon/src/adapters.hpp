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

/// One typed adapter per pipeline event: the message a client reads for it. What reaches which
/// client is decided once, later, by that client's WATCH policy (and what the pipeline emits at
/// all by PipelineConfig::emit_*), not here.
[[nodiscard]] proto::Sample to_proto(const core::SampleOut& sample);
[[nodiscard]] proto::Position to_proto(const core::PositionUpdate& position);
[[nodiscard]] proto::StrokeStart to_proto(const core::StrokeStarted& start);
[[nodiscard]] proto::Gap to_proto(const core::GapFilled& gap);
/// With its trajectory (`path`, as the pipeline computed it); no `time` (the daemon stamps it).
[[nodiscard]] proto::Stroke to_proto(const core::StrokeEnded& stroke);
/// Every sensor's self-calibration as STATUS reports it (1.6; SI: m/s^2, radians), `applied` when
/// the pipeline uses the engaged fit; nullopt when self-calibration is off. `file` and
/// `file_error` are left to the caller (the daemon keeps the file).
[[nodiscard]] std::optional<proto::SelfCalibration> to_proto_self_calibration(
    const core::Pipeline& pipeline);
/// Any event, through the adapter of its type.
[[nodiscard]] proto::Message to_message(const core::Event& event);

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
