// The receiver session with I/O: locate -> open -> ReceiverProtocol -> samples, with reconnects.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <spdlog/logger.h>

#include "zstar/driver/asio.hpp"
#include "zstar/driver/byte_stream.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/device_locator.hpp"
#include "zstar/driver/path_watcher.hpp"
#include "zstar/driver/protocol.hpp"
#include "zstar/driver/serial_byte_stream.hpp"

namespace zstar::driver {

struct ReceiverOptions {
    ReceiverConfig protocol;
    SerialOptions serial;
    std::chrono::milliseconds backoff_initial{100};   ///< first retry after a failure or unplug
    std::chrono::milliseconds backoff_max{2000};      ///< cap of the doubling back-off
    std::chrono::milliseconds min_wake_interval{50};  ///< wake() never rescans faster than this
    bool watch_path = true;                           ///< inotify on the device path's directory
    std::string record_path;  ///< capture file ("" = none); never overwritten (CAPTURE.md)
    CaptureMetadata record_metadata;
    /// A dirty capture buffer is written out this long after it became dirty, even when no
    /// more bytes arrive (with CaptureWriter's own 500 ms age check on append: at most 0.5 s
    /// of recording is only in memory).
    std::chrono::milliseconds record_flush_interval{250};
};

/// What the receiver's recording (ReceiverOptions::record_path) is doing.
struct RecordingState {
    /// Recording is on: a capture file is open, or (after reopen_recording()) a new one will
    /// be created on the next bytes. False without record_path, or once recording stopped.
    bool active = false;
    /// The file being (or last) written; may differ from record_path, which is never
    /// overwritten. "" before the first file.
    std::string path;
    std::uint64_t bytes = 0;     ///< bytes in `path` written out (header included)
    std::uint64_t buffered = 0;  ///< bytes waiting in memory (written within 0.5 s)
    /// Why recording stopped ("No space left on device; the file ends at byte ..."); ""
    /// while active or when not recording.
    std::string stopped_reason;
};

/// Protocol link events plus the link's comings and goings (samples go to the Receiver's
/// SampleSink). Called on the receiver's executor.
class ReceiverListener : public ProtocolListener {
public:
    virtual void on_connected(const std::string& path) { static_cast<void>(path); }
    virtual void on_disconnected(const std::error_code& ec, std::string_view reason) {
        static_cast<void>(ec);
        static_cast<void>(reason);
    }
};

struct ReceiverStats {
    std::uint64_t open_attempts = 0;
    std::uint64_t opens = 0;
    std::uint64_t disconnects = 0;
    std::uint64_t protocol_failures = 0;
    std::uint64_t wakeups = 0;  ///< handler invocations: reads, timers, open attempts
    std::uint64_t bytes_read = 0;
    std::uint64_t bytes_written = 0;
};

/// Owns the port and runs the session on `executor` (single-threaded use: call every method
/// from that executor, or before run()). Never throws from handlers; reconnects forever with a
/// capped back-off until stop(). A failure to open the capture file throws from start(); a
/// write failure later stops the recording at a record boundary (recording() says why) and
/// streaming goes on. Link events go to `link`; samples and gaps go straight from the protocol to
/// `samples`. Both must outlive the receiver.
class Receiver : private ProtocolListener {
public:
    using StreamOpener =
        std::function<std::unique_ptr<ByteStream>(const std::string& path, std::error_code& ec)>;

    Receiver(boost::asio::any_io_executor executor,
             std::unique_ptr<DeviceLocator> locator,
             ReceiverOptions options,
             ReceiverListener& link,
             SampleSink& samples,
             std::shared_ptr<spdlog::logger> logger = nullptr);
    ~Receiver() override;
    Receiver(const Receiver&) = delete;
    Receiver& operator=(const Receiver&) = delete;

    /// Replaces how ports are opened (default: SerialByteStream::open). For tests.
    void set_stream_opener(StreamOpener opener) { opener_ = std::move(opener); }

    void start();
    void stop() noexcept;
    /// A hint that the device may have appeared (hot-plug, inotify): rescan soon.
    void wake();

    [[nodiscard]] LinkState state() const noexcept { return state_; }
    [[nodiscard]] const ReceiverStats& stats() const noexcept { return stats_; }
    [[nodiscard]] const ProtocolStats& protocol_stats() const noexcept { return protocol_.stats(); }
    [[nodiscard]] const FramerStats& framer_stats() const noexcept {
        return protocol_.framer_stats();
    }
    [[nodiscard]] const ReceiverProtocol& protocol() const noexcept { return protocol_; }
    /// The port open, being opened, or last open ("" before the first).
    [[nodiscard]] const std::string& port() const noexcept { return port_; }

    /// The recording's state, for STATUS (cheap: a few strings copied).
    [[nodiscard]] RecordingState recording() const;
    /// For SIGHUP: flushes and closes the current capture; the next bytes go to a new file,
    /// chosen by the same no-clobber rule from record_path (so usually `name.N.ext`). Also
    /// resumes a recording that a write error stopped. A no-op without record_path.
    void reopen_recording();

private:
    // ProtocolListener: forwarded to the user's listener after the receiver's own bookkeeping.
    void on_state(LinkState state, std::string_view reason) override;
    void on_sensor(const SensorInfo& info) override;
    void on_async(const AsyncAnswer& answer) override;

    void attempt_open();
    void schedule_retry(std::chrono::milliseconds delay);
    void read();
    void pump();
    void flush_writes();
    void arm_timer();
    void disconnect(const std::error_code& ec, std::string_view reason);
    void set_link_state(LinkState state, std::string_view reason);
    void record(Direction direction, std::span<const std::byte> bytes) noexcept;
    void open_recording();  ///< throws, as CaptureWriter::open
    void flush_recording() noexcept;
    void stop_recording(const std::error_code& ec) noexcept;
    void arm_record_timer() noexcept;

    boost::asio::any_io_executor executor_;
    std::unique_ptr<DeviceLocator> locator_;
    ReceiverOptions options_;
    ReceiverListener& listener_;
    std::shared_ptr<spdlog::logger> log_;
    ReceiverProtocol protocol_;
    StreamOpener opener_;
    PathWatcher watcher_;
    CaptureWriter capture_;
    Clock::time_point capture_start_{};
    boost::asio::steady_timer record_timer_;
    bool record_timer_armed_ = false;
    bool record_reopen_pending_ = false;  ///< reopen_recording(): a new file on the next bytes
    std::string record_stopped_reason_;

    std::shared_ptr<ByteStream> stream_;
    std::uint64_t generation_ = 0;  ///< bumps on every close: late handlers of old ports return
    std::vector<std::byte> read_buffer_;
    std::vector<std::byte> write_queue_;
    std::shared_ptr<std::vector<std::byte>> write_in_flight_;

    boost::asio::steady_timer protocol_timer_;
    /// When protocol_timer_ fires, if a wait is pending. The protocol's deadline moves later
    /// with every frame; the timer is set again only when it must fire earlier than it will.
    std::optional<Clock::time_point> protocol_timer_at_;
    boost::asio::steady_timer retry_timer_;
    bool retry_pending_ = false;
    bool running_ = false;
    Clock::time_point last_attempt_{};
    std::chrono::milliseconds backoff_;
    LinkState state_ = LinkState::Stopped;
    std::string port_;
    std::error_code last_open_error_;
    bool stale_reported_ = false;  ///< the first stale of a connection was logged at info
    ReceiverStats stats_;
};

}  // namespace zstar::driver
