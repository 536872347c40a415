// `zstarctl probe`: first contact with a real receiver. Finds the stick, learns which of the
// protocol's undocumented choices it makes (driver/PROTOCOL-NOTES.md), and writes the zstard
// configuration keys that differ from the defaults. It talks to the tty directly, so it refuses
// while zstard holds the port.
//
// The measurements are pure functions of bytes and frames (probe_analysis), so they are tested
// without a port; run_probe does the I/O, every wait bounded by a deadline.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"

namespace zstar::ctl {

/// Exit codes of `zstarctl probe` (README "zstarctl probe").
inline constexpr int kProbeOk = 0;          ///< the receiver works with the written configuration
inline constexpr int kProbeFailed = 1;      ///< another failure (the config file not written, ...)
inline constexpr int kProbeNoDevice = 3;    ///< nothing that could be the receiver, or no such path
inline constexpr int kProbeNoAnswer = 4;    ///< the port opened, nothing usable came back
inline constexpr int kProbePermission = 5;  ///< the tty exists but this user may not open it
inline constexpr int kProbeBusy = 6;        ///< another program (zstard) holds the port
inline constexpr int kProbeHungUp = 7;      ///< the receiver went away during the probe
/// The configuration is written, but a step it depends on failed (Stream: the frame rate is far
/// from 30/s; Still: the pen moved, or |a| at rest is more than 5 % off 1 g).
inline constexpr int kProbeCheckFailed = 8;
inline constexpr int kProbeInterrupted = 130;  ///< Ctrl-C (SIGINT) or SIGTERM: nothing written

struct ProbeOptions {
    std::string device = "auto";  ///< a tty path, or auto: the Find step's best candidate
    std::string out;              ///< config file to write; empty: stdout
    std::string record;           ///< session capture (the printed lines plus every byte), "" none
    bool yes = false;             ///< nobody at the keyboard: skip the steps that need a person
    double stream_seconds = 3.0;  ///< Stream step
    double still_seconds = 3.0;   ///< Still step
    /// Per button; 0 skips the Buttons step. Unset: 15 s, or 0 with --yes.
    std::optional<double> button_timeout_s;
    std::string sysfs_root = "/sys";  ///< Find step (tests, containers)
    std::string dev_root = "/dev";    ///< Find step: /dev/serial/by-id and the tty nodes
    /// Called when the Buttons step asks for button 1, 2, 3 (tests arm a scheduled press here).
    std::function<void(int button)> on_button_prompt;
    /// The keyboard (main.cpp: standard input), -1 none: each line typed on it (Enter) skips the
    /// button asked for. Read only when poll() says there are bytes, and only those bytes.
    int input_fd = -1;
    /// Asserts DTR and RTS on the open port's descriptor; false if the port has no modem lines.
    /// Empty: TIOCMBIS. (Tests: a pty has no modem lines, so the fake's DTR is set from here.)
    std::function<bool(int fd)> assert_modem_lines;
};

/// Runs the six steps, printing each as it goes to `io.out`, and returns an exit code above.
/// `io.stop_requested` (Ctrl-C) is polled at least every 100 ms in every wait and between the
/// steps: it stops the probe with kProbeInterrupted, and no configuration is written.
int run_probe(const ProbeOptions& options, Io& io);

// --- the measurements (probe_analysis.cpp), sans-I/O -----------------------------------------

/// One burst frame as the Stream step keeps it.
struct ProbeFrame {
    std::uint8_t sensor = 0;
    std::uint32_t ticks = 0;
    std::uint8_t manage = 0;
    bool mode16 = false;
    unsigned samples = 0;
    std::uint8_t status = 0;
    std::vector<std::array<std::int16_t, 3>> counts;  ///< as read most significant byte first
    double arrival_s = 0;  ///< host time it was read, from the start of the burst
};

/// The frame rate is measured twice. By the stick's own clock (the timestamps), which a loaded
/// host cannot disturb: the frames received per second of radio time, so lost frames lower it.
/// And by the host's clock, between the first and the last frame read: a stick that sends
/// frames faster than their timestamps say (a buffer played out, a wrong clock) shows there.
struct StreamStats {
    std::uint64_t frames = 0;
    double frame_rate_hz = 0;   ///< per sensor, averaged, by the timestamps
    double host_rate_hz = 0;    ///< per sensor, averaged, by the arrival times
    double step_mean_us = 0;    ///< timestamp step between consecutive frames of one sensor
    double step_jitter_us = 0;  ///< standard deviation of that step
    std::uint64_t lost_frames = 0;
    std::vector<unsigned> samples_per_frame;  ///< distinct values seen
    std::uint64_t manage_mismatches = 0;      ///< manage byte contradicting the frame's layout
    std::uint16_t sensors_seen = 0;
    std::uint8_t status_always_set = 0;  ///< status bits set in every frame
};
StreamStats analyse_stream(const std::vector<ProbeFrame>& frames);
/// Whether the rates are those of a working stick: 20-40 frames/s by the timestamps, and the
/// host's figure within a factor of 2 of that (frames neither played out from a buffer nor
/// held back).
[[nodiscard]] bool plausible_rate(const StreamStats& st);

/// A sensor's `K` calibration in counts.
struct ProbeCalibration {
    std::array<double, 3> zero_g{};
    std::array<double, 3> one_g{};
    [[nodiscard]] bool plausible() const;  ///< every axis: 1 g - 0 g is a sensible count span
};

/// The mean magnitude in g of 16-bit samples read most (and least) significant byte first.
struct ByteOrderVerdict {
    double msb_first_g = 0;
    double lsb_first_g = 0;
    [[nodiscard]] bool msb_first() const;  ///< the order whose magnitude is closer to 1 g
};
ByteOrderVerdict judge_sample_order(const std::vector<ProbeFrame>& frames16,
                                    const ProbeCalibration& k16);

/// Which status bit follows a button: a bit that was clear, turns set and clears again.
class ButtonBitFinder {
public:
    explicit ButtonBitFinder(std::uint8_t ignore_mask = 0)
        : ignore_(ignore_mask) {}
    /// Feeds one frame's status byte; returns the bit once one was pressed and released.
    std::optional<unsigned> feed(std::uint8_t status);
    /// Starts over for the next button (bits already found stay ignored).
    void next(unsigned found_bit);

private:
    std::uint8_t ignore_;
    std::uint8_t previous_ = 0;
    std::optional<unsigned> pressed_;
};

/// Noise of the Still step.
struct StillStats {
    std::array<double, 3> sd_counts{};
    std::array<double, 3> sd_ms2{};
    double mean_g = 0;  ///< mean |a| in g with the `K` calibration
    std::uint64_t samples = 0;
};
StillStats analyse_still(const std::vector<ProbeFrame>& frames,
                         unsigned sensor,
                         const ProbeCalibration& k);

/// What the probe learnt, for the Write step.
struct ProbeFindings {
    std::optional<std::uint16_t> usb_product_id;  ///< of the stick found (nullopt: not via USB)
    std::string device;                           ///< path to put in `daemon.device` ("" = auto)
    bool ascii_index = false;
    bool mask_msb_first = true;
    std::optional<bool> sample_msb_first;  ///< nullopt: not measured (no 16-bit mode)
    bool strict_manage_byte = true;
    std::array<std::uint8_t, 3> button_bits{0, 1, 2};
    std::vector<std::string> notes;  ///< measured facts, as comments at the top
    /// Per key: what was measured (the comment above it).
    std::string index_why, mask_why, sample_why, manage_why, buttons_why, device_why, pid_why;
};
/// The zstard configuration with exactly the keys that differ from the defaults, each with a
/// comment saying what was measured.
std::string probe_config_text(const ProbeFindings& findings);

}  // namespace zstar::ctl
