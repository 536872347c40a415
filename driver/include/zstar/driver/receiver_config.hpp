// Every choice the ZSTAR3 documentation leaves open, as named configuration with the defaults of
// docs/receiver-protocol.md section 10, plus the session's timing.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <string>

namespace zstar::driver {

/// How `N` encodes the sensor index (undocumented).
enum class IndexEncoding : std::uint8_t {
    Raw,    ///< 0x00..0x0F (default)
    Ascii,  ///< '0'..'9', 'A'..'F'
};

struct ReceiverConfig {
    // --- protocol choices -------------------------------------------------------------------
    bool mode16 = false;           ///< select 16-bit mode (`r`) instead of 8-bit (`R`)
    std::string r_replies = "zZ";  ///< accepted replies to `r` (the manuals disagree)
    IndexEncoding index_encoding = IndexEncoding::Raw;
    bool mask_msb_first = true;          ///< byte order of the 16-bit masks of `X`, `x`, `n`
    bool sample_msb_first = true;        ///< byte order of 16-bit samples in burst frames
    bool strict_manage_byte = true;      ///< reject frames whose manage byte contradicts the length
    std::uint16_t sensor_mask = 0xFFFF;  ///< sensors to stream, intersected with the connected ones
    /// Bit of the frame status byte `ss` (and of `v`'s `s`) that holds buttons 1..3.
    std::array<std::uint8_t, 3> button_bits{0, 1, 2};
    /// 16-bit samples carry the 8-bit reading in the high byte: shift used when a frame's layout
    /// differs from the mode the calibration (`K`) was read in.
    unsigned justify_shift = 8;
    /// Counts per g assumed when `K` is missing or degenerate (0 g == 1 g).
    double default_counts_per_g = 63.0;
    bool read_identification = true;  ///< send `W` per sensor during start-up

    // --- timing --------------------------------------------------------------------------------
    std::chrono::milliseconds drain_after_stop{200};      ///< wait after `x` before flushing input
    std::chrono::milliseconds reply_timeout{300};         ///< per command attempt
    unsigned attempts = 3;                                ///< tries per command before giving up
    std::chrono::milliseconds no_sensor_retry{1000};      ///< re-read `n` while no sensor is awake
    std::chrono::milliseconds burst_start_timeout{1000};  ///< first frame after `X`
    unsigned burst_start_attempts = 2;                    ///< `X` tries before polling
    bool polling_fallback = true;                         ///< poll with N/v if bursts never come
    std::chrono::milliseconds poll_interval{8};           ///< per sensor, about 120 Hz
    std::chrono::milliseconds stale_after{100};           ///< 3 radio periods without a frame
    std::chrono::milliseconds keepalive_interval{5000};   ///< `C` while streaming (liveness)
    std::chrono::milliseconds rearm_after{3000};          ///< resend `X` while stale this long
    double frame_period_ticks = 8333.333333333333;        ///< 30 Hz radio period in 4 us ticks
};

}  // namespace zstar::driver
