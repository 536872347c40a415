// The daemon's core object: receiver (driver) -> pipeline (core) -> fan-out to clients (proto),
// one Asio event loop, systemd notification and the watchdog.
#pragma once

#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <spdlog/logger.h>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/asio.hpp"
#include "zstar/driver/receiver.hpp"
#include "zstar/driver/usb_locator.hpp"
#include "zstar/sensors.hpp"
#include "zstar/version.hpp"

#include "adapters.hpp"
#include "client_server.hpp"
#include "igtl_output.hpp"
#include "igtl_server.hpp"
#include "sd_notify.hpp"
#include "self_calibration_store.hpp"

namespace zstar::fake {
class PtyStick;
}

namespace zstar::daemon {

/// The built-in fake receiver (`--simulate`): simulated strokes on an internal pty.
struct SimulateOptions {
    bool enabled = false;
    std::uint64_t seed = 1;
    std::string preset = "replica";  ///< replica or full
    unsigned sensors = 1;
};

struct ServiceOptions {
    std::string device = "auto";  ///< a tty path, or "auto" (USB discovery)
    std::vector<std::uint16_t> usb_product_ids{0x0120};
    std::string usb_serial;
    driver::ReceiverOptions receiver;  ///< protocol choices, back-off, --record
    core::PipelineConfig pipeline;
    ClientServerOptions clients;
    IgtlServerOptions igtl;  ///< OpenIGTLink: off unless a port is set or a socket inherited
    IgtlOutputOptions igtl_output;
    SimulateOptions simulate;
    /// The directory zstard may create for its socket when it is missing ($RUNTIME_DIRECTORY,
    /// else /run/zstard); a socket elsewhere needs an existing directory.
    std::string runtime_directory = "/run/zstard";
    std::string release = kRelease;  ///< the VERSION banner's release
    /// Finished strokes kept for ?STROKES (1.4; `daemon.stroke_history`), 0: none.
    std::size_t stroke_history = 32;
    /// Where the self-calibration is kept (`calibration.self_calibration_file`, else
    /// `<pipeline.calibration>.self`, else $STATE_DIRECTORY/self-calibration); "": not kept.
    std::string self_calibration_file;
    bool self_calibration_file_set = false;  ///< the key was given (even as "none")
};

/// The last finished strokes, for ?STROKES (1.4): the STROKE lines already made for the
/// broadcast (with and without path), shared with every client queue that holds them, so
/// keeping and sending them copies nothing. Single-threaded.
class StrokeHistory {
public:
    explicit StrokeHistory(std::size_t capacity)
        : capacity_(capacity) {}

    /// Keeps a stroke of `sensor`; past `capacity` strokes the oldest goes (none are kept with
    /// capacity 0).
    void add(unsigned sensor,
             std::shared_ptr<const std::string> with_path,
             std::shared_ptr<const std::string> without_path) {
        if (capacity_ == 0) {
            return;
        }
        if (entries_.size() == capacity_) {
            entries_.pop_front();
        }
        entries_.push_back(Entry{sensor, std::move(with_path), std::move(without_path)});
    }

    /// The last `request.last` strokes (default, and at most, all kept) of `request.sensor`
    /// (default -1: every sensor), oldest first, with their path unless `request.path` is
    /// false.
    [[nodiscard]] StrokeHistoryReply select(const proto::StrokesRequest& request) const {
        StrokeHistoryReply reply;
        constexpr std::uint32_t kAll = std::numeric_limits<std::uint32_t>::max();
        reply.limit = static_cast<std::uint32_t>(std::min<std::size_t>(capacity_, kAll));
        const std::size_t want = std::min<std::size_t>(request.last.value_or(kAll), capacity_);
        const int sensor = request.sensor.value_or(-1);
        const bool path = request.path.value_or(true);
        for (auto it = entries_.rbegin(); it != entries_.rend() && reply.lines.size() < want;
             ++it) {
            if (sensor < 0 || static_cast<int>(it->sensor) == sensor) {
                reply.lines.push_back(path || !it->without_path ? it->with_path : it->without_path);
            }
        }
        std::reverse(reply.lines.begin(), reply.lines.end());
        return reply;
    }

    [[nodiscard]] std::size_t size() const noexcept { return entries_.size(); }
    [[nodiscard]] std::size_t capacity() const noexcept { return capacity_; }

private:
    struct Entry {
        unsigned sensor = 0;
        std::shared_ptr<const std::string> with_path;
        std::shared_ptr<const std::string> without_path;
    };
    std::size_t capacity_;
    std::deque<Entry> entries_;
};

struct ServiceLoggers {
    std::shared_ptr<spdlog::logger> daemon;
    std::shared_ptr<spdlog::logger> driver;
    std::shared_ptr<spdlog::logger> clients;
    std::shared_ptr<spdlog::logger> igtl;  ///< may be null (then the clients logger is used)
};

/// Single-threaded: constructed, started and stopped on the io_context's thread.
class Service final : private driver::ReceiverListener,
                      private core::EventSink,
                      private RequestHandler {
public:
    Service(boost::asio::io_context& io,
            ServiceOptions options,
            Notifier& notifier,
            ServiceLoggers loggers);
    ~Service() override;
    Service(const Service&) = delete;
    Service& operator=(const Service&) = delete;

    /// Starts the fake receiver (if simulating), the client socket and the receiver, then
    /// tells systemd READY=1. Throws std::system_error / std::invalid_argument on setup errors.
    void start();
    /// STOPPING=1, a farewell to the clients, then everything closes; `done` runs when the
    /// clients' queues are flushed (or after a short bound).
    void stop();

    [[nodiscard]] const ClientServer& clients() const noexcept { return *clients_; }
    /// The OpenIGTLink server, or null when it is off.
    [[nodiscard]] const IgtlServer* igtl() const noexcept { return igtl_server_.get(); }
    [[nodiscard]] const driver::Receiver& receiver() const noexcept { return *receiver_; }
    [[nodiscard]] const core::Pipeline& pipeline() const noexcept { return pipeline_; }
    [[nodiscard]] std::uint64_t strokes() const noexcept { return strokes_; }
    /// The self-calibration file, or null when it is not kept (off, or no place for it).
    [[nodiscard]] const SelfCalibrationStore* self_calibration_store() const noexcept {
        return self_calibration_.get();
    }
    /// Path of the device actually used (the internal pty when simulating).
    [[nodiscard]] std::string device_path() const;
    /// One line for the log (SIGUSR1): link state, counters, strokes, clients.
    [[nodiscard]] std::string status_summary();
    /// SIGHUP: closes the recording and goes on in a new file (never over an existing one).
    /// False if nothing is being recorded.
    bool reopen_recording();

private:
    // driver::ReceiverListener
    void on_state(driver::LinkState state, std::string_view reason) override;
    void on_sensor(const driver::SensorInfo& info) override;
    void on_connected(const std::string& path) override;
    void on_disconnected(const std::error_code& ec, std::string_view reason) override;
    // core::EventSink
    void on_event(const core::Event& event) override;
    void publish(const core::SampleOut& sample);
    void publish(const core::PositionUpdate& position);
    void publish(const core::StrokeStarted& start);
    void publish(const core::GapFilled& gap);
    void publish(const core::StrokeEnded& ended);
    // RequestHandler
    proto::Version version() override;
    proto::Devices devices() override;
    proto::Status status() override;
    proto::Poll poll() override;
    StrokeHistoryReply strokes(const proto::StrokesRequest& request) override;

    proto::Device device_message() const;
    void publish_device();
    void arm_watchdog();

    boost::asio::io_context& io_;
    ServiceOptions options_;
    Notifier& notifier_;
    ServiceLoggers log_;
    std::unique_ptr<fake::PtyStick> fake_;
    core::Pipeline pipeline_;
    PipelineFeeder feeder_;  ///< driver samples into pipeline_, events back to this
    std::unique_ptr<ClientServer> clients_;
    std::unique_ptr<IgtlServer> igtl_server_;
    std::unique_ptr<IgtlOutput> igtl_;
    std::unique_ptr<driver::Receiver> receiver_;
    std::unique_ptr<SelfCalibrationStore> self_calibration_;  ///< null: not persisted
    driver::UsbLocator* usb_ = nullptr;  ///< owned by the receiver's locator, when auto
    boost::asio::steady_timer watchdog_timer_;

    std::array<std::optional<proto::Sample>, kMaxSensors> last_sample_{};
    std::array<std::optional<proto::Position>, kMaxSensors> last_position_{};
    std::uint64_t strokes_ = 0;
    /// After options_ (declaration order): its capacity is the option.
    StrokeHistory stroke_history_{options_.stroke_history};
    std::uint64_t samples_at_last_ping_ = 0;
    bool connected_ = false;
    bool stopping_ = false;
};

/// ISO 8601 UTC with milliseconds, e.g. "2026-12-12T12:00:00.123Z".
std::string iso8601_now();

}  // namespace zstar::daemon
