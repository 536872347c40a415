// Offline decoding of captures and raw receiver files into samples, the way the live session
// would have decoded them: host commands in a capture set the reply expectations, `R`/`r` the
// work mode, `N` the focus and `K` the calibration; a raw file is treated as a burst stream.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "zstar/driver/capture.hpp"
#include "zstar/driver/framer.hpp"
#include "zstar/driver/receiver_config.hpp"
#include "zstar/driver/sample_decoder.hpp"

namespace zstar::driver {

class CaptureDecoder {
public:
    explicit CaptureDecoder(const ReceiverConfig& config);

    /// Decodes every record of `capture` in order. Deterministic: depends only on the bytes.
    void decode(const Capture& capture, SampleSink& sink);

    /// Streaming use: bytes the host wrote / the receiver sent, in the order they happened.
    void on_host_bytes(std::span<const std::uint8_t> bytes);
    void on_device_bytes(std::span<const std::uint8_t> bytes, SampleSink& sink);

    /// A raw file has no host side: burst frames are decoded from the first byte.
    void assume_streaming() noexcept { streaming_ = true; }

    [[nodiscard]] const FramerStats& framer_stats() const noexcept { return framer_.stats(); }
    [[nodiscard]] const DecoderStats& decoder_stats() const noexcept { return decoder_.stats(); }
    [[nodiscard]] bool mode16() const noexcept { return config_.mode16; }

private:
    void drain(SampleSink& sink);

    ReceiverConfig config_;
    Framer framer_;
    SampleDecoder decoder_;
    std::uint8_t last_command_ = 0;
    std::uint8_t focus_ = 0;
    bool streaming_ = false;
};

}  // namespace zstar::driver
