// The receiver session as a sans-I/O state machine: start-up sequence, one command outstanding,
// time-outs and retries, burst streaming, polling fallback, decoding to samples and gap events.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "zstar/driver/commands.hpp"
#include "zstar/driver/frame.hpp"
#include "zstar/driver/framer.hpp"
#include "zstar/driver/host_watch.hpp"
#include "zstar/driver/receiver_config.hpp"
#include "zstar/driver/sample_decoder.hpp"
#include "zstar/sensors.hpp"

namespace zstar::driver {

using Clock = std::chrono::steady_clock;

/// Where the link to the receiver stands. Receiver adds the states around an open port.
enum class LinkState : std::uint8_t {
    Absent,       ///< no device found; retrying with back-off
    Opening,      ///< opening and configuring the port
    Handshaking,  ///< stop, drain, mode select, hello
    Configuring,  ///< reading the sensor mask, identification and calibration
    NoSensors,    ///< the receiver answers but no sensor board is awake
    Streaming,    ///< burst frames are arriving
    Polling,      ///< the stick would not burst; polling with N/v
    Stale,        ///< streaming, but no frame for `stale_after`
    Stopped,
};
[[nodiscard]] std::string_view to_string(LinkState state) noexcept;

/// The framer settings that the receiver configuration carries.
[[nodiscard]] FramerConfig framer_config(const ReceiverConfig& config) noexcept;

struct SensorInfo {
    std::uint8_t index = 0;
    std::array<std::uint8_t, 5> identification{};  ///< `W` reply, codes undocumented
    bool identified = false;
    AxisCalibration calibration;
};

struct ProtocolStats {
    std::uint64_t commands_sent = 0;
    std::uint64_t retries = 0;
    std::uint64_t timeouts = 0;
    std::uint64_t polled_samples = 0;
    std::uint64_t unexpected_sensor_frames = 0;  ///< frames from sensors not enabled
    std::uint64_t async_answers = 0;
    std::uint64_t bad_replies = 0;
};

/// Receives the session's link events (samples and gaps go to a separate SampleSink); called
/// synchronously from the ReceiverProtocol methods.
class ProtocolListener {
public:
    virtual ~ProtocolListener() = default;
    virtual void on_state(LinkState state, std::string_view reason) = 0;
    virtual void on_sensor(const SensorInfo& info) = 0;
    virtual void on_async(const AsyncAnswer& answer) { static_cast<void>(answer); }
};

/// Drive it with start() once the port is open, on_bytes() for what was read and on_timer() at
/// deadline(). Write take_output() to the port after every call; discard the port's pending
/// input when take_input_flush() is true. When failed() the port should be closed and reopened.
/// Link events go to `link`, decoded samples and gaps (burst and polled) to `samples`; both must
/// outlive the protocol.
class ReceiverProtocol {
public:
    ReceiverProtocol(ReceiverConfig config, ProtocolListener& link, SampleSink& samples);

    void start(Clock::time_point now);
    void on_bytes(std::span<const std::uint8_t> bytes, Clock::time_point now);
    void on_timer(Clock::time_point now);

    [[nodiscard]] std::optional<Clock::time_point> deadline() const noexcept;
    [[nodiscard]] std::vector<std::uint8_t> take_output();
    [[nodiscard]] bool take_input_flush() noexcept;

    [[nodiscard]] bool failed() const noexcept { return static_cast<bool>(failure_); }
    [[nodiscard]] std::error_code failure() const noexcept { return failure_; }
    [[nodiscard]] const std::string& failure_reason() const noexcept { return failure_reason_; }
    [[nodiscard]] LinkState state() const noexcept { return state_; }
    [[nodiscard]] const ProtocolStats& stats() const noexcept { return stats_; }
    [[nodiscard]] const FramerStats& framer_stats() const noexcept { return framer_.stats(); }
    [[nodiscard]] const DecoderStats& decoder_stats() const noexcept { return decoder_.stats(); }
    [[nodiscard]] std::uint16_t streaming_mask() const noexcept { return stream_mask_; }
    [[nodiscard]] const std::array<SensorInfo, kMaxSensors>& sensors() const noexcept {
        return sensors_;
    }
    [[nodiscard]] const ReceiverConfig& config() const noexcept { return config_; }

private:
    enum class Step : std::uint8_t {
        Idle,
        Draining,
        SelectMode,
        Hello,
        ReadConnected,
        Focus,
        Identify,
        Calibrate,
        StartBurst,
        Streaming,
        Keepalive,
        PollFocus,
        Poll,
    };

    void send(const Command& command, Clock::time_point now);
    void retry_or_fail(Clock::time_point now);
    void fail(std::error_code ec, std::string_view reason);
    void set_state(LinkState state, std::string_view reason);
    void handle_reply(const Reply& reply, Clock::time_point now);
    void handle_frame(const BurstFrame& frame, Clock::time_point now);
    void next_sensor_step(Clock::time_point now);
    void begin_streaming(Clock::time_point now);
    void poll_next(Clock::time_point now);
    void decode_calibration(const Reply& reply);
    void emit_polled(const Reply& reply, Clock::time_point now);
    void note_wakeup(Clock::time_point now) noexcept;

    ReceiverConfig config_;
    ProtocolListener& link_;
    SampleSink& samples_;
    Framer framer_;
    SampleDecoder decoder_;
    ProtocolStats stats_;
    std::error_code failure_;
    std::string failure_reason_;
    LinkState state_ = LinkState::Stopped;
    Step step_ = Step::Idle;

    std::vector<std::uint8_t> output_;
    bool input_flush_ = false;
    Command pending_;
    unsigned attempt_ = 0;
    std::optional<Clock::time_point> reply_deadline_;
    std::optional<Clock::time_point> step_deadline_;  ///< draining, burst start, polling, retry

    std::uint16_t connected_mask_ = 0;
    std::uint16_t stream_mask_ = 0;
    unsigned sensor_cursor_ = 0;  ///< next sensor to configure / poll
    unsigned burst_attempts_ = 0;
    std::array<SensorInfo, kMaxSensors> sensors_{};
    std::array<std::uint64_t, kMaxSensors> poll_seq_{};
    Clock::time_point next_rearm_{};
    bool focused_ = false;
    Clock::time_point epoch_start_{};
    Clock::time_point last_frame_{};
    Clock::time_point next_keepalive_{};
    bool got_frame_ = false;
    /// Per sensor: when its last accepted frame arrived, while the host has been running since
    /// (every call is a wake-up); the decoder measures silences longer than half a timer wrap
    /// with it. CaptureDecoder keeps one the same way from a capture's record times.
    HostWatch watch_;
};

}  // namespace zstar::driver
