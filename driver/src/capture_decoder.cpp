// CaptureDecoder: replays the host/device conversation of a capture through framer + decoder.
#include "zstar/driver/capture_decoder.hpp"

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <system_error>
#include <variant>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "zstar/driver/protocol.hpp"

namespace zstar::driver {
namespace {

/// Reads into `buffer` until it is full or the file ends; the bytes read, or -1 (errno set).
std::ptrdiff_t read_full(int fd, std::span<std::uint8_t> buffer) noexcept {
    std::size_t got = 0;
    while (got < buffer.size()) {
        const ssize_t n = ::read(fd, buffer.data() + got, buffer.size() - got);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            return -1;
        }
        if (n == 0) {
            break;
        }
        got += static_cast<std::size_t>(n);
    }
    return static_cast<std::ptrdiff_t>(got);
}

class FileDescriptor {
public:
    explicit FileDescriptor(int fd) noexcept
        : fd_(fd) {}
    FileDescriptor(const FileDescriptor&) = delete;
    FileDescriptor& operator=(const FileDescriptor&) = delete;
    ~FileDescriptor() {
        if (fd_ >= 0) {
            ::close(fd_);
        }
    }
    [[nodiscard]] int get() const noexcept { return fd_; }

private:
    int fd_;
};

}  // namespace

CaptureDecoder::CaptureDecoder(const ReceiverConfig& config)
    : config_(config)
    , framer_(framer_config(config))
    , decoder_(config)
    , watch_(HostWatch::away_after(config)) {}

void CaptureDecoder::decode(const Capture& capture, SampleSink& sink) {
    if (capture.raw) {
        assume_streaming();
    }
    for (const auto& record : capture.records) {
        const std::span<const std::uint8_t> bytes(
            reinterpret_cast<const std::uint8_t*>(record.bytes.data()), record.bytes.size());
        // A raw file's one record has time 0: it is not a host time.
        const auto time =
            capture.raw ? std::nullopt : std::optional<std::chrono::nanoseconds>(record.time);
        if (record.direction == Direction::ToDevice) {
            on_host_bytes(bytes, time);
        } else {
            on_device_bytes(bytes, sink, time);
        }
    }
}

bool CaptureDecoder::decode_raw_file(const std::string& path, SampleSink& sink) {
    const FileDescriptor fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
    struct stat st {};
    if (fd.get() < 0 || ::fstat(fd.get(), &st) != 0 || !S_ISREG(st.st_mode) ||
        static_cast<std::uint64_t>(st.st_size) > Capture::kMaxFileBytes) {
        return false;
    }
    // A multiple of on_device_bytes' 4 KiB pieces, so the framer is fed what decode() feeds it.
    std::vector<std::uint8_t> buffer(std::size_t{64} * 1024);
    std::ptrdiff_t got = read_full(fd.get(), buffer);
    if (got < 0 ||
        !is_raw_capture(std::as_bytes(std::span(buffer).first(static_cast<std::size_t>(got))))) {
        return false;
    }
    assume_streaming();
    while (got > 0) {
        const auto n = static_cast<std::size_t>(got);
        on_device_bytes(std::span(buffer).first(n), sink);
        if (n < buffer.size()) {
            break;  // the end of the file
        }
        got = read_full(fd.get(), buffer);
        if (got < 0) {
            const int err = errno;
            throw std::system_error(err, std::generic_category(), "cannot read capture " + path);
        }
    }
    return true;
}

void CaptureDecoder::host_activity(std::optional<std::chrono::nanoseconds> time) noexcept {
    now_ = time;
    if (time) {
        watch_.wake(*time);  // a record is a host wake-up, as a read or a write is live
    } else {
        watch_.forget();
    }
}

void CaptureDecoder::on_host_bytes(std::span<const std::uint8_t> bytes,
                                   std::optional<std::chrono::nanoseconds> time) {
    host_activity(time);
    host_pending_.insert(host_pending_.end(), bytes.begin(), bytes.end());
    std::span<const std::uint8_t> rest(host_pending_);
    while (!rest.empty()) {
        const command::Recognised recognised = command::recognise(rest, config_);
        if (recognised.truncated) {
            break;  // the rest of its parameters come with the next host bytes
        }
        apply(recognised, rest.front());
        rest = rest.subspan(recognised.consumed);
    }
    host_pending_.erase(host_pending_.begin(),
                        host_pending_.end() - static_cast<std::ptrdiff_t>(rest.size()));
}

void CaptureDecoder::apply(const command::Recognised& recognised, std::uint8_t letter) {
    last_command_ = letter;
    if (!recognised.command) {
        return;  // not a command the driver sends: no reply expected, no state changed
    }
    const Command& cmd = *recognised.command;
    switch (letter) {
        case 'x':
            streaming_ = false;
            break;
        case 'R':
        case 'r': {
            // The live session selects the mode right after opening the port: a new epoch.
            config_.mode16 = letter == 'r';
            const auto epoch = decoder_.epoch() + 1;
            decoder_ = SampleDecoder(config_);
            decoder_.reset(epoch);
            if (now_) {
                watch_.reset(*now_);
            } else {
                watch_.forget();
            }
            break;
        }
        case 'N':
            focus_ = recognised.sensor;
            break;
        case 'X':
            streaming_ = true;
            break;
        default:
            break;
    }
    if (cmd.reply.length > 0) {
        framer_.expect_reply(cmd.reply);
    }
}

void CaptureDecoder::on_device_bytes(std::span<const std::uint8_t> bytes,
                                     SampleSink& sink,
                                     std::optional<std::chrono::nanoseconds> time) {
    host_activity(time);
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
            // The same host-time hint as ReceiverProtocol::handle_frame, from the record times.
            const auto since_last = now_ ? watch_.since_last(burst->sensor, *now_) : std::nullopt;
            if (decoder_.decode(*burst, sink, since_last) && now_) {
                watch_.accepted(burst->sensor, *now_);
            }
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
