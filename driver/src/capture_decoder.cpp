// CaptureDecoder: replays the host/device conversation of a capture through framer + decoder.
#include "zstar/driver/capture_decoder.hpp"

#include <algorithm>
#include <variant>

#include "zstar/driver/commands.hpp"
#include "zstar/driver/protocol.hpp"

namespace zstar::driver {
namespace {

/// Parameter bytes that follow each command letter the host may have sent.
std::size_t parameter_bytes(std::uint8_t letter) {
    switch (letter) {
        case 'N':
        case 'g':
        case 'M':
        case 'a':
        case '>':
            return 1;
        case 'X':
        case 'h':
        case 'j':
        case 'L':
            return 2;
        default:
            return 0;
    }
}

}  // namespace

CaptureDecoder::CaptureDecoder(const ReceiverConfig& config)
    : config_(config)
    , framer_(framer_config(config))
    , decoder_(config) {}

void CaptureDecoder::decode(const Capture& capture, SampleSink& sink) {
    if (capture.raw) {
        assume_streaming();
    }
    for (const auto& record : capture.records) {
        const std::span<const std::uint8_t> bytes(
            reinterpret_cast<const std::uint8_t*>(record.bytes.data()), record.bytes.size());
        if (record.direction == Direction::ToDevice) {
            on_host_bytes(bytes);
        } else {
            on_device_bytes(bytes, sink);
        }
    }
}

void CaptureDecoder::on_host_bytes(std::span<const std::uint8_t> bytes) {
    std::size_t i = 0;
    while (i < bytes.size()) {
        const std::uint8_t letter = bytes[i];
        const std::size_t params = parameter_bytes(letter);
        const std::uint8_t param0 = i + 1 < bytes.size() ? bytes[i + 1] : 0;
        i += 1 + params;
        std::optional<Command> cmd;
        switch (letter) {
            case 'x':
                streaming_ = false;
                cmd = command::stop_burst();
                break;
            case 'R':
            case 'r': {
                config_.mode16 = letter == 'r';
                const auto epoch = decoder_.epoch() + 1;
                decoder_ = SampleDecoder(config_);
                decoder_.reset(epoch);
                cmd = command::select_mode(config_);
                break;
            }
            case 'C':
                cmd = command::hello();
                break;
            case 'n':
                cmd = command::read_connected();
                break;
            case 'N':
                focus_ = static_cast<std::uint8_t>(param0 & 0x0FU);
                cmd = command::focus(focus_, config_.index_encoding);
                break;
            case 'W':
                cmd = command::identify();
                break;
            case 'K':
                cmd = command::calibration(config_.mode16);
                break;
            case 'X':
                streaming_ = true;
                cmd = command::start_burst(0, config_.mask_msb_first);
                break;
            case 'v':
                cmd = command::poll_extended();
                break;
            default:
                break;
        }
        last_command_ = letter;
        if (cmd && cmd->reply.length > 0) {
            framer_.expect_reply(cmd->reply);
        }
    }
}

void CaptureDecoder::on_device_bytes(std::span<const std::uint8_t> bytes, SampleSink& sink) {
    // Feed in read-sized pieces, as the live session does: the framer bounds its buffer.
    constexpr std::size_t kChunk = 4096;
    for (std::size_t at = 0; at < bytes.size(); at += kChunk) {
        framer_.feed(bytes.subspan(at, std::min(kChunk, bytes.size() - at)));
        drain(sink);
    }
}

void CaptureDecoder::drain(SampleSink& sink) {
    while (auto frame = framer_.next()) {
        if (const auto* burst = std::get_if<BurstFrame>(&*frame)) {
            if (!streaming_) {
                continue;  // the live session drops these too
            }
            static_cast<void>(decoder_.decode(*burst, sink));
        } else if (const auto* reply = std::get_if<Reply>(&*frame)) {
            if (last_command_ == 'K') {
                if (auto cal = parse_calibration(*reply, config_.mode16)) {
                    decoder_.set_calibration(focus_, *cal);
                }
            }
        }
    }
}

}  // namespace zstar::driver
