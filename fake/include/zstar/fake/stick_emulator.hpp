// Sans-I/O emulation of the ZSTAR3 USB stick: answers commands and produces burst frames byte for
// byte as docs/receiver-protocol.md (section 10 defaults) describes. Written independently of the
// driver.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "zstar/sensors.hpp"

namespace zstar::fake {

/// One sample of one sensor, in 8-bit counts (the 16-bit layout puts them in the high byte).
struct SensorSample {
    std::array<std::int16_t, 3> counts{};
    std::uint8_t buttons = 0;  ///< bit 0..2 = buttons 1..3
};

/// Where the samples come from: the simulator, a constant pose, or a test script.
/// Returns nullopt when the scenario is exhausted (the stick then sends no more frames).
using SampleSource = std::function<std::optional<SensorSample>(unsigned sensor)>;

/// The choices the ZSTAR3 documentation leaves open (driver/PROTOCOL-NOTES.md), as a real stick
/// might make them. The defaults are the driver's defaults (docs/receiver-protocol.md section 10);
/// each other value is one that a driver's ReceiverConfig can be set to, so that every probe and
/// configuration path is exercised without hardware.
struct Dialect {
    std::uint8_t r_reply = 'z';  ///< reply to `r` ('z' default, 'Z' tolerated by drivers)
    /// `N` takes the index as ASCII '0'-'9', 'A'-'F'. Another byte (a raw 0x00..0x0F) is not an
    /// index this stick knows: it is consumed and not answered, as a driver speaking the other
    /// encoding would see it. The raw stick masks the byte with 0x0F, so ASCII works there too.
    bool ascii_index = false;
    /// 16-bit masks of `n`, `X` and `x` least significant byte first.
    bool mask_lsb_first = false;
    /// 16-bit samples of burst frames (and of `V`/`v` in 16-bit mode) least significant byte first.
    bool sample_lsb_first = false;
    std::array<std::uint8_t, 3> button_bits{0, 1, 2};  ///< bit of `ss` for buttons 1..3
    /// Answers nothing (commands are consumed and ignored, no frames) until the host asserts DTR
    /// (set_dtr). A pty carries no modem lines: on a PtyStick the test sets DTR (set_dtr).
    bool needs_dtr = false;
    /// The USB product ID it would enumerate with (0x0120 is ZSTAR's). A pty has none: test beds
    /// that describe the fake as a USB device (a sysfs tree, umockdev) take it from here.
    std::uint16_t usb_product_id = 0x0120;
};

struct StickConfig {
    unsigned sensors = 1;            ///< connected sensors 0..sensors-1 (1..kMaxSensors)
    unsigned samples_per_frame = 4;  ///< 1, 2 or 4 (30/60/120 Hz)
    std::uint32_t first_ticks = 0x100000;
    Dialect dialect;
    std::string info_text = "ZSTAR3 fake receiver (zstar-fake)\r\n";
    /// false: a stick that will not burst. `X` is still answered (`x` + connected mask) but no
    /// frames follow, like a stick whose sensors never transmit.
    bool bursts = true;
    /// `M` with a rate code 0, 1 or 2 changes samples_per_frame to 1, 2 or 4 (other codes are
    /// answered but ignored). false: `M` is answered and never changes the rate.
    bool rate_settable = true;
    std::uint16_t netnum = 0x1234;                 ///< reply to `H` (MSB first)
    std::uint8_t rf_channel = 5;                   ///< reply to `A`
    std::uint8_t stick_state = 1;                  ///< reply to `B`
    std::array<std::uint8_t, 2> rssi{0xB4, 0xB0};  ///< reply to `S`
    std::array<std::uint8_t, 5> identity{0x02, 0x01, 0x00, 0x03, 0x00};  ///< reply to `W`
    /// The `K` calibration, 8-bit counts at 0 g and at 1 g per axis (x0 x1 y0 y1 z0 z1); in
    /// 16-bit mode the same values in the high byte.
    std::array<std::uint8_t, 6> calibration{0, 0x3F, 0, 0x3F, 0, 0x3F};
};

/// Radio period in ticks of 4 us: 33.333 ms = 25000 ticks per 3 periods.
inline constexpr std::uint32_t kTicksPerThreePeriods = 25000;
/// Timestamps wrap at 24 bits.
inline constexpr std::uint32_t kTicksMask = 0xFFFFFF;

/// Command interpreter + frame generator. Not thread-safe; PtyStick serialises access.
///
/// Behaviour not fixed by the protocol (documented here, tested in stick_emulator_test.cpp):
/// - Commands: parameter counts N 1, X 2, g 1, M 1, a 1, h 2, J addr len data[len], j 2, L 2,
///   P 5, > 1, k 6 (8-bit) / 12 (16-bit), Q 1; every other byte has none. Unknown bytes are
///   ignored; forbidden ones (Z h Q k a and '0'-'9') are counted and do nothing at all.
/// - Async answers `{` cmd RR II `}` (g M J j L l P p >) are emitted at the start of the next
///   next_period() output, whether bursting or not.
/// - Timestamps advance only over generated (or skipped) bursting periods: 8333, 8333, 8334
///   ticks, repeating (exactly 33.333 ms on average), mod 2^24.
/// - V/v report the focused sensor's latest sample. While bursting that is the last burst
///   sample; while not bursting, each V/v pulls a fresh sample from the source (sensors transmit
///   all the time), so polling is a live data path.
class StickEmulator {
public:
    StickEmulator(StickConfig config, SampleSource source);

    /// Consumes host bytes (commands may be split across calls) and returns the reply bytes.
    std::vector<std::uint8_t> on_host_bytes(std::span<const std::uint8_t> bytes);

    /// Burst bytes for one 33.33 ms radio period (one frame per enabled sensor), empty when not
    /// bursting, nullopt when the source is exhausted. Pending async answers come first.
    std::optional<std::vector<std::uint8_t>> next_period();

    /// Replay mode: from now on the burst payload is `bytes`, split before each '[' into chunks,
    /// one chunk per bursting period, verbatim (the SampleSource is no longer used for frames).
    /// The chunks run out ⇒ next_period() returns nullopt.
    void set_burst_bytes(std::vector<std::uint8_t> bytes);

    /// Advances the radio clock by `periods` without sending anything (lost radio periods).
    void skip_periods(std::uint64_t periods) noexcept;

    /// The host's DTR line (Dialect::needs_dtr). Starts deasserted; reset() keeps it (the line
    /// belongs to the host).
    void set_dtr(bool asserted) noexcept { dtr_ = asserted; }
    /// false while a needs_dtr stick is waiting for DTR: it neither answers nor bursts.
    [[nodiscard]] bool answering() const noexcept { return !config_.dialect.needs_dtr || dtr_; }

    /// Power-on state: not bursting, 8-bit, focus 0, no pending command or async answer,
    /// timestamps from first_ticks again, rate from the config. The sample source (or replay
    /// position) and the counters/host log carry on.
    void reset();

    [[nodiscard]] bool bursting() const noexcept { return bursting_; }
    [[nodiscard]] bool mode16() const noexcept { return mode16_; }
    [[nodiscard]] std::uint64_t frames_generated() const noexcept { return frames_; }
    /// Every byte the host has written, in order (to check for stray writes).
    [[nodiscard]] const std::vector<std::uint8_t>& host_bytes() const noexcept { return host_log_; }
    /// Commands seen that the protocol forbids the host to send (Z, h, Q, k, a, hex digits 0-9).
    [[nodiscard]] std::uint64_t forbidden_commands() const noexcept { return forbidden_; }

    [[nodiscard]] bool exhausted() const noexcept { return exhausted_; }
    [[nodiscard]] bool has_pending_async() const noexcept { return !async_.empty(); }
    [[nodiscard]] std::uint16_t burst_mask() const noexcept { return burst_mask_; }
    [[nodiscard]] std::uint16_t connected_mask() const noexcept;
    [[nodiscard]] std::uint8_t focus() const noexcept { return focus_; }
    [[nodiscard]] std::uint32_t ticks() const noexcept { return ticks_; }
    [[nodiscard]] unsigned samples_per_frame() const noexcept { return samples_per_frame_; }
    [[nodiscard]] const StickConfig& config() const noexcept { return config_; }

private:
    /// Length of the command at pending_[at] (including the letter), or nullopt if more bytes
    /// are needed to know it.
    [[nodiscard]] std::optional<std::size_t> command_length(std::size_t at) const;
    void execute(std::span<const std::uint8_t> command, std::vector<std::uint8_t>& reply);
    void queue_async(std::uint8_t command, std::span<const std::uint8_t> data = {});
    void append_frame(unsigned sensor,
                      std::span<const SensorSample> samples,
                      std::vector<std::uint8_t>& out) const;
    [[nodiscard]] std::uint8_t status_byte(std::uint8_t buttons) const noexcept;
    [[nodiscard]] SensorSample poll_sample(unsigned sensor);
    void advance_ticks() noexcept;
    void append_mask(std::vector<std::uint8_t>& out, std::uint16_t mask) const;
    void append_sample_word(std::vector<std::uint8_t>& out, std::uint16_t word) const;

    StickConfig config_;
    SampleSource source_;
    std::vector<std::uint8_t> pending_;  ///< incomplete command bytes
    std::vector<std::uint8_t> host_log_;
    bool bursting_ = false;
    bool mode16_ = false;
    std::uint16_t burst_mask_ = 0;
    std::uint8_t focus_ = 0;
    std::uint32_t ticks_ = 0;
    std::uint64_t frames_ = 0;
    std::uint64_t forbidden_ = 0;
    bool dtr_ = false;

    bool exhausted_ = false;
    unsigned samples_per_frame_ = 4;
    unsigned period_phase_ = 0;  ///< 0..2: which of 8333/8333/8334 comes next
    std::uint8_t g_select_ = 0;
    std::array<std::uint8_t, 256> registers_{};  ///< digital sensor registers (J/j)
    std::array<std::optional<SensorSample>, kMaxSensors> last_sample_{};
    std::deque<std::vector<std::uint8_t>> async_;
    bool replay_ = false;
    std::deque<std::vector<std::uint8_t>> replay_chunks_;
};

/// Splits a byte stream before each '[' (the first chunk holds whatever precedes the first '[').
std::vector<std::vector<std::uint8_t>> split_before_frames(std::span<const std::uint8_t> bytes);

}  // namespace zstar::fake
