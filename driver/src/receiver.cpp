// Receiver: the port's lifecycle around ReceiverProtocol (open, read loop, timers, back-off).
#include "zstar/driver/receiver.hpp"

#include <algorithm>
#include <array>
#include <ctime>

#include <spdlog/sinks/null_sink.h>

#include "zstar/driver/error.hpp"

namespace zstar::driver {
namespace {

std::shared_ptr<spdlog::logger> null_logger() {
    return std::make_shared<spdlog::logger>("driver",
                                            std::make_shared<spdlog::sinks::null_sink_mt>());
}

constexpr std::size_t kReadChunk = 4096;
/// A protocol timer due this soon when a later deadline is known is moved at once rather than
/// left to fire early (see arm_timer); more than one radio period (33 ms), less than stale_after.
constexpr auto kTimerMoveWindow = std::chrono::milliseconds(50);

}  // namespace

Receiver::Receiver(boost::asio::any_io_executor executor,
                   std::unique_ptr<DeviceLocator> locator,
                   ReceiverOptions options,
                   ReceiverListener& link,
                   SampleSink& samples,
                   std::shared_ptr<spdlog::logger> logger)
    : executor_(executor)
    , locator_(std::move(locator))
    , options_(std::move(options))
    , listener_(link)
    , log_(logger ? std::move(logger) : null_logger())
    , protocol_(options_.protocol, *this, samples)
    , watcher_(executor, [this] { wake(); })
    , record_timer_(executor)
    , read_buffer_(kReadChunk)
    , protocol_timer_(executor)
    , retry_timer_(executor)
    , backoff_(options_.backoff_initial) {
    opener_ = [this](const std::string& path, std::error_code& ec) -> std::unique_ptr<ByteStream> {
        return SerialByteStream::open(executor_, path, options_.serial, ec);
    };
}

Receiver::~Receiver() {
    stop();
}

void Receiver::start() {
    if (running_) {
        return;
    }
    if (!options_.record_path.empty() && !capture_.is_open()) {
        open_recording();  // a setup error: throws to the caller
    }
    running_ = true;
    if (options_.watch_path) {
        if (auto* path_locator = dynamic_cast<PathLocator*>(locator_.get())) {
            std::error_code ec;
            watcher_.watch(path_locator->path(), ec);
            if (ec) {
                log_->warn("cannot watch {} for the device to appear ({}); relying on retries",
                           path_locator->path(),
                           ec.message());
            }
        }
    }
    attempt_open();
}

void Receiver::stop() noexcept {
    if (!running_) {
        return;
    }
    running_ = false;
    ++generation_;
    retry_pending_ = false;
    retry_timer_.cancel();
    protocol_timer_.cancel();
    protocol_timer_at_.reset();
    watcher_.stop();
    if (stream_) {
        stream_->close();
        stream_.reset();
    }
    record_timer_.cancel();
    record_timer_armed_ = false;
    flush_recording();
    set_link_state(LinkState::Stopped, "stopped");
}

void Receiver::wake() {
    if (!running_ || stream_) {
        return;  // connected already: nothing to rescan
    }
    const auto now = Clock::now();
    const auto earliest = last_attempt_ + options_.min_wake_interval;
    const auto delay = std::chrono::duration_cast<std::chrono::milliseconds>(
        std::max(earliest - now, Clock::duration::zero()));
    backoff_ = options_.backoff_initial;
    schedule_retry(delay);
}

void Receiver::schedule_retry(std::chrono::milliseconds delay) {
    retry_pending_ = true;
    retry_timer_.expires_after(delay);
    const auto gen = generation_;
    retry_timer_.async_wait([this, gen](const boost::system::error_code& ec) {
        if (ec || gen != generation_ || !running_) {
            return;
        }
        retry_pending_ = false;
        attempt_open();
    });
}

void Receiver::attempt_open() {
    ++stats_.wakeups;
    ++stats_.open_attempts;
    last_attempt_ = Clock::now();
    std::error_code ec;
    std::string path = locator_->find_port(ec);
    std::unique_ptr<ByteStream> stream;
    if (!ec) {
        port_ = path;  // the port being opened: what the `opening` state reports
        set_link_state(LinkState::Opening, path);
        stream = opener_(path, ec);
    }
    if (ec || !stream) {
        if (!ec) {
            ec = make_error_code(Errc::DeviceNotFound);
        }
        // Log each distinct reason once; a device that stays absent must not fill the journal.
        if (ec != last_open_error_) {
            log_->warn("receiver {}: {}; retrying", locator_->describe(), ec.message());
            last_open_error_ = ec;
        }
        set_link_state(LinkState::Absent, ec.message());
        const auto delay = backoff_;
        backoff_ = std::min(backoff_ * 2, options_.backoff_max);
        schedule_retry(delay);
        return;
    }
    last_open_error_.clear();
    stale_reported_ = false;
    ++stats_.opens;
    port_ = path;
    stream_ = std::move(stream);
    ++generation_;
    write_queue_.clear();
    write_in_flight_.reset();
    log_->info("receiver opened on {}", path);
    listener_.on_connected(path);
    if (options_.watch_path) {
        // Follow the node we actually opened (USB discovery resolves to /dev/ttyACMn).
        std::error_code watch_ec;
        watcher_.watch(path, watch_ec);
    }
    protocol_.start(Clock::now());
    read();
    pump();
}

void Receiver::read() {
    const auto gen = generation_;
    auto stream = stream_;
    stream->async_read_some(
        read_buffer_, [this, gen, stream](const std::error_code& ec, std::size_t n) {
            if (gen != generation_) {
                return;  // the port was closed meanwhile
            }
            ++stats_.wakeups;
            if (ec) {
                disconnect(ec, "read failed");
                return;
            }
            stats_.bytes_read += n;
            const std::span<const std::byte> bytes(read_buffer_.data(), n);
            record(Direction::FromDevice, bytes);
            protocol_.on_bytes(std::span<const std::uint8_t>(
                                   reinterpret_cast<const std::uint8_t*>(bytes.data()), n),
                               Clock::now());
            pump();
            if (gen == generation_) {
                read();
            }
        });
}

void Receiver::pump() {
    if (!stream_) {
        return;
    }
    if (protocol_.take_input_flush()) {
        stream_->discard_input();
    }
    const auto out = protocol_.take_output();
    if (!out.empty()) {
        const auto* first = reinterpret_cast<const std::byte*>(out.data());
        write_queue_.insert(write_queue_.end(), first, first + out.size());
        flush_writes();
    }
    if (protocol_.failed()) {
        ++stats_.protocol_failures;
        disconnect(protocol_.failure(), protocol_.failure_reason());
        return;
    }
    arm_timer();
}

void Receiver::flush_writes() {
    if (write_in_flight_ || write_queue_.empty() || !stream_) {
        return;
    }
    write_in_flight_ = std::make_shared<std::vector<std::byte>>();
    write_in_flight_->swap(write_queue_);
    record(Direction::ToDevice, *write_in_flight_);
    const auto gen = generation_;
    auto buffer = write_in_flight_;
    stream_->async_write(*buffer, [this, gen, buffer](const std::error_code& ec, std::size_t n) {
        if (gen != generation_) {
            return;
        }
        ++stats_.wakeups;
        write_in_flight_.reset();
        if (ec) {
            disconnect(ec, "write failed");
            return;
        }
        stats_.bytes_written += n;
        flush_writes();
    });
}

void Receiver::arm_timer() {
    // Setting a timer again cancels its pending wait, and the cancelled completion is one more
    // turn of the event loop: doing that for every frame (the stale deadline moves with each)
    // doubled the loop's wake-ups. A timer that fires too early finds the later deadline and
    // waits again; one without a deadline finds none and stops. But a timer that would fire
    // within kTimerMoveWindow is moved now, on the frame's own wake-up: that costs one
    // timerfd_settime, where letting it fire for nothing costs a wake-up of its own and two. While
    // frames arrive (every 33 ms, deadline 100 ms after the last), the timer then never fires.
    const auto deadline = protocol_.deadline();
    if (!deadline) {
        return;
    }
    if (protocol_timer_at_ && *protocol_timer_at_ <= *deadline) {
        if (*protocol_timer_at_ == *deadline ||
            *protocol_timer_at_ - Clock::now() >= kTimerMoveWindow) {
            return;
        }
    }
    protocol_timer_.expires_at(*deadline);
    protocol_timer_at_ = *deadline;
    const auto gen = generation_;
    protocol_timer_.async_wait([this, gen](const boost::system::error_code& ec) {
        if (ec == boost::asio::error::operation_aborted) {
            return;  // set again (moved), or stopped: that code owns the state
        }
        protocol_timer_at_.reset();
        if (ec || gen != generation_ || !stream_) {
            return;
        }
        ++stats_.wakeups;
        const auto now = Clock::now();
        if (const auto next = protocol_.deadline(); next && *next > now) {
            arm_timer();  // the deadline moved on since the timer was set
            return;
        }
        protocol_.on_timer(now);
        pump();
    });
}

void Receiver::disconnect(const std::error_code& ec, std::string_view reason) {
    ++generation_;
    protocol_timer_.cancel();
    protocol_timer_at_.reset();
    if (stream_) {
        stream_->close();
        stream_.reset();
    }
    write_queue_.clear();
    write_in_flight_.reset();
    flush_recording();
    ++stats_.disconnects;
    log_->warn("receiver on {} lost: {} ({})", port_, reason, ec.message());
    listener_.on_disconnected(ec, reason);
    set_link_state(LinkState::Absent, reason);
    if (!running_) {
        return;
    }
    // Close at once, then back off: a hung-up tty reports readiness forever and would spin.
    const auto delay = backoff_;
    backoff_ = std::min(backoff_ * 2, options_.backoff_max);
    schedule_retry(delay);
}

void Receiver::set_link_state(LinkState state, std::string_view reason) {
    if (state == state_) {
        return;
    }
    state_ = state;
    listener_.on_state(state, reason);
}

void Receiver::record(Direction direction, std::span<const std::byte> bytes) noexcept {
    if (bytes.empty()) {
        return;
    }
    if (record_reopen_pending_) {
        record_reopen_pending_ = false;
        try {
            open_recording();
        } catch (const std::exception& e) {
            record_stopped_reason_ = e.what();
            log_->error("recording stopped: {}; streaming continues", e.what());
            return;
        }
    }
    if (!capture_.is_open()) {
        return;
    }
    std::error_code ec;
    capture_.append(direction, Clock::now() - capture_start_, bytes, ec);
    if (ec) {
        stop_recording(ec);
        return;
    }
    arm_record_timer();
}

void Receiver::open_recording() {
    CaptureMetadata meta = options_.record_metadata;
    meta.emplace("device", locator_->describe());
    meta.emplace("mode", options_.protocol.mode16 ? "16-bit" : "8-bit");
    {
        const std::time_t now = std::time(nullptr);
        std::tm utc{};
        std::array<char, 32> text{};
        if (::gmtime_r(&now, &utc) != nullptr &&
            std::strftime(text.data(), text.size(), "%Y-%m-%dT%H:%M:%SZ", &utc) > 0) {
            meta.emplace("recorded", text.data());
        }
    }
    const CaptureFileChoice choice = capture_.open(options_.record_path, meta);
    capture_start_ = Clock::now();
    record_reopen_pending_ = false;
    record_stopped_reason_.clear();
    if (choice.skipped.empty()) {
        log_->info("recording to {}", choice.path);
        return;
    }
    const std::size_t more = choice.skipped.size() - 1;
    std::string why = more == 0 ? choice.requested + " exists"
                                : choice.requested + " and " + std::to_string(more) +
                                      (more == 1 ? " numbered name" : " numbered names") +
                                      " after it exist";
    for (const std::string& link : choice.skipped_symlinks) {
        why += "; " + link + " is a symbolic link, not followed";
    }
    log_->warn("recording to {} ({}; existing files are never overwritten)", choice.path, why);
}

void Receiver::arm_record_timer() noexcept {
    if (record_timer_armed_ || !capture_.dirty()) {
        return;
    }
    try {
        record_timer_.expires_after(options_.record_flush_interval);
        record_timer_.async_wait([this](const boost::system::error_code& ec) {
            if (ec) {
                return;  // cancelled (stop, reopen, destruction): whoever cancelled has flushed
            }
            ++stats_.wakeups;
            record_timer_armed_ = false;
            flush_recording();
        });
        record_timer_armed_ = true;
    } catch (...) {
        flush_recording();  // no timer (out of memory): do not leave the bytes in memory
    }
}

void Receiver::flush_recording() noexcept {
    if (!capture_.is_open()) {
        return;
    }
    std::error_code ec;
    capture_.flush(ec);
    if (ec) {
        stop_recording(ec);
    }
}

void Receiver::stop_recording(const std::error_code& ec) noexcept {
    capture_.close();  // already closed after a write error; otherwise whole records stay
    record_timer_.cancel();
    record_timer_armed_ = false;
    try {
        record_stopped_reason_ = capture_.failed() ? capture_.failure() : ec.message();
    } catch (...) {  // NOLINT(bugprone-empty-catch): the reason stays empty, the log says it
    }
    log_->error("recording to {} stopped: {}; streaming continues",
                capture_.path(),
                capture_.failed() ? capture_.failure() : ec.message());
}

RecordingState Receiver::recording() const {
    RecordingState s;
    if (options_.record_path.empty()) {
        return s;
    }
    s.active = capture_.is_open() || record_reopen_pending_;
    s.path = capture_.path();
    s.bytes = capture_.bytes_written();
    s.buffered = capture_.bytes_buffered();
    if (!s.active) {
        s.stopped_reason = record_stopped_reason_;
    }
    return s;
}

void Receiver::reopen_recording() {
    if (options_.record_path.empty()) {
        return;
    }
    record_timer_.cancel();
    record_timer_armed_ = false;
    if (capture_.is_open()) {
        std::error_code ec;
        capture_.close(ec);
        if (ec) {
            log_->error("recording to {}: closing it failed: {}",
                        capture_.path(),
                        capture_.failed() ? capture_.failure() : ec.message());
        } else {
            log_->info("recording: closed {} ({} bytes); the next bytes go to a new file",
                       capture_.path(),
                       capture_.bytes_written());
        }
    }
    record_reopen_pending_ = true;
    record_stopped_reason_.clear();
}

void Receiver::on_state(LinkState state, std::string_view reason) {
    if (state == LinkState::Streaming || state == LinkState::Polling ||
        state == LinkState::NoSensors) {
        backoff_ = options_.backoff_initial;  // the device works: next loss retries quickly
    }
    if (state != state_) {
        // Stale/streaming flips with every burst of radio loss: state them once, then at debug.
        const bool flip = state == LinkState::Stale ||
                          (state == LinkState::Streaming && state_ == LinkState::Stale);
        if (flip && stale_reported_) {
            log_->debug("receiver {}: {} ({})", port_, to_string(state), reason);
        } else {
            log_->info("receiver {}: {} ({})", port_, to_string(state), reason);
        }
        stale_reported_ = stale_reported_ || state == LinkState::Stale;
    }
    set_link_state(state, reason);
}

void Receiver::on_sensor(const SensorInfo& info) {
    listener_.on_sensor(info);
}
void Receiver::on_async(const AsyncAnswer& answer) {
    listener_.on_async(answer);
}

}  // namespace zstar::driver
