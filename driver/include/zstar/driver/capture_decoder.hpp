// Offline decoding of captures and raw receiver files into samples, the way the live session
// would have decoded them: host commands in a capture set the reply expectations, `R`/`r` the
// work mode, `N` the focus and `K` the calibration; a raw file is treated as a burst stream.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "zstar/driver/capture.hpp"
#include "zstar/driver/commands.hpp"
#include "zstar/driver/framer.hpp"
#include "zstar/driver/host_watch.hpp"
#include "zstar/driver/receiver_config.hpp"
#include "zstar/driver/sample_decoder.hpp"

namespace zstar::driver {

class CaptureDecoder {
public:
    explicit CaptureDecoder(const ReceiverConfig& config);

    /// Decodes every record of `capture` in order. Deterministic: depends only on the capture.
    /// The records' host times measure long silences as the live session did (HostWatch: only
    /// while records keep coming, no pause longer than the session's timers allow); a raw file
    /// has no times and is decoded from the device clock alone.
    void decode(const Capture& capture, SampleSink& sink);

    /// Streaming use: bytes the host wrote / the receiver sent, in the order they happened. A
    /// command cut short at the end of `bytes` is completed by the next host bytes. `time`:
    /// when, on the capture's clock (CaptureRecord::time); without it no host time is known and
    /// the next frames are decoded from the device clock alone.
    void on_host_bytes(std::span<const std::uint8_t> bytes,
                       std::optional<std::chrono::nanoseconds> time = std::nullopt);
    void on_device_bytes(std::span<const std::uint8_t> bytes,
                         SampleSink& sink,
                         std::optional<std::chrono::nanoseconds> time = std::nullopt);

    /// A raw file has no host side: burst frames are decoded from the first byte.
    void assume_streaming() noexcept { streaming_ = true; }

    /// Decodes the raw file at `path` as decode(Capture::load(path), sink) would, reading it
    /// 64 KiB at a time instead of holding it in memory (the same framer input: both feed 4 KiB
    /// pieces). Returns false, having decoded nothing, when the file is anything else: a capture,
    /// not a regular file, over Capture::kMaxFileBytes, not openable or readable at the start;
    /// the caller then uses Capture::load, which reads it or says what is wrong. A read error
    /// later, after samples went out, throws std::system_error naming the file.
    bool decode_raw_file(const std::string& path, SampleSink& sink);

    [[nodiscard]] const FramerStats& framer_stats() const noexcept { return framer_.stats(); }
    [[nodiscard]] const DecoderStats& decoder_stats() const noexcept { return decoder_.stats(); }
    [[nodiscard]] bool mode16() const noexcept { return config_.mode16; }

private:
    void host_activity(std::optional<std::chrono::nanoseconds> time) noexcept;
    void apply(const command::Recognised& recognised, std::uint8_t letter);
    void drain(SampleSink& sink);

    ReceiverConfig config_;
    Framer framer_;
    SampleDecoder decoder_;
    HostWatch watch_;
    std::optional<std::chrono::nanoseconds> now_;  ///< time of the bytes being decoded
    std::vector<std::uint8_t> host_pending_;       ///< a command cut short by the last host bytes
    std::uint8_t last_command_ = 0;
    std::uint8_t focus_ = 0;
    bool streaming_ = false;
};

}  // namespace zstar::driver
