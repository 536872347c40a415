// Service: wiring of receiver, pipeline and clients; DEVICE events, POLL/STATUS answers, watchdog.
#include "service.hpp"

#include <cerrno>
#include <ctime>
#include <filesystem>

#include <sys/stat.h>

#include "zstar/driver/usb_locator.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/proto/codec.hpp"

#include "config.hpp"

namespace zstar::daemon {
namespace {

bool is_active(driver::LinkState s) {
    return s == driver::LinkState::Streaming || s == driver::LinkState::Polling ||
           s == driver::LinkState::Stale;
}

}  // namespace

std::string iso8601_now() {
    const auto now = std::chrono::system_clock::now();
    const std::time_t secs = std::chrono::system_clock::to_time_t(now);
    const auto ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() %
        1000;
    std::tm tm{};
    gmtime_r(&secs, &tm);
    char buf[40];
    const std::size_t n = std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
    std::snprintf(buf + n, sizeof buf - n, ".%03dZ", static_cast<int>(ms));
    return buf;
}

Service::Service(boost::asio::io_context& io,
                 ServiceOptions options,
                 Notifier& notifier,
                 ServiceLoggers loggers)
    : io_(io)
    , options_(std::move(options))
    , notifier_(notifier)
    , log_(std::move(loggers))
    , pipeline_(options_.pipeline)
    , feeder_(pipeline_, static_cast<core::EventSink&>(*this))
    , watchdog_timer_(io) {
    RequestHandler& handler = *this;  // the bases are private: convert here, inside the class
    clients_ =
        std::make_unique<ClientServer>(io.get_executor(), options_.clients, handler, log_.clients);
    if (!options_.self_calibration_file.empty() &&
        options_.pipeline.self_calibration.mode != core::SelfCalibrationMode::Off) {
        self_calibration_ =
            std::make_unique<SelfCalibrationStore>(options_.self_calibration_file, log_.daemon);
    }
    if (IgtlServer::enabled(options_.igtl)) {
        igtl_server_ = std::make_unique<IgtlServer>(
            io.get_executor(), options_.igtl, log_.igtl ? log_.igtl : log_.clients);
        // Validates the device-name patterns (throws std::invalid_argument).
        igtl_ =
            std::make_unique<IgtlOutput>(io.get_executor(), *igtl_server_, options_.igtl_output);
    }
}

Service::~Service() = default;

std::string Service::device_path() const {
    if (fake_) {
        return fake_->device_path();
    }
    if (receiver_ && !receiver_->port().empty()) {
        return receiver_->port();
    }
    return options_.device;
}

void Service::start() {
    if (self_calibration_) {
        self_calibration_->load(pipeline_);  // before any sample: the fit applies from the start
    } else if (options_.pipeline.self_calibration.mode != core::SelfCalibrationMode::Off) {
        log_.daemon->info(
            "self-calibration: {} and not kept across restarts (no calibration file, no "
            "$STATE_DIRECTORY: set [calibration] self_calibration_file)",
            core::to_string(options_.pipeline.self_calibration.mode));
    }
    std::unique_ptr<driver::DeviceLocator> locator;
    if (options_.simulate.enabled) {
        sim::SimConfig sim;
        sim.seed = options_.simulate.seed;
        sim.preset = options_.simulate.preset == "full" ? sim::Preset::Full : sim::Preset::Replica;
        fake::PtyStickOptions fo;
        fo.stick.sensors = options_.simulate.sensors;
        fo.pacing = fake::Pacing::RealTime;
        fake_ = std::make_unique<fake::PtyStick>(fo, fake::simulated_source(sim));
        fake_->start();
        log_.daemon->info("simulated receiver on {} (seed {}, preset {}, {} sensor(s))",
                          fake_->device_path(),
                          options_.simulate.seed,
                          options_.simulate.preset,
                          options_.simulate.sensors);
        locator = std::make_unique<driver::PathLocator>(fake_->device_path());
    } else if (options_.device == "auto") {
        driver::UsbMatch match;
        match.product_ids = options_.usb_product_ids;
        match.serial = options_.usb_serial;
        auto usb = std::make_unique<driver::UsbLocator>(match);
        usb_ = usb.get();
        locator = std::move(usb);
    } else {
        locator = std::make_unique<driver::PathLocator>(options_.device);
    }
    driver::ReceiverListener& link = *this;
    // Samples go straight from the driver to the pipeline; the service sees only link events.
    receiver_ = std::make_unique<driver::Receiver>(
        io_.get_executor(), std::move(locator), options_.receiver, link, feeder_, log_.driver);
    if (usb_ != nullptr) {
        std::error_code ec;
        // Hot-plug arrivals only wake the receiver to rescan; the callback runs on libusb's thread.
        if (!usb_->enable_hotplug([this] { boost::asio::post(io_, [this] { receiver_->wake(); }); },
                                  ec)) {
            log_.daemon->info("USB hot-plug notification unavailable{}; rescanning with back-off",
                              ec ? " (" + ec.message() + ")" : "");
        }
    }
    if (options_.clients.listen_fd < 0) {
        // Outside systemd nobody made the runtime directory (/run/zstard): make it, 0755 whatever
        // the umask, one level only. Any other missing directory is a mistake in the path.
        const auto dir = std::filesystem::path(options_.clients.socket_path).parent_path();
        std::error_code ec;
        if (!dir.empty() && !std::filesystem::exists(dir, ec)) {
            if (dir != std::filesystem::path(options_.runtime_directory)) {
                throw ConfigError("socket " + options_.clients.socket_path + ": directory " +
                                  dir.string() + " does not exist");
            }
            if (::mkdir(dir.c_str(), 0755) != 0 && errno != EEXIST) {
                throw std::system_error(errno, std::generic_category(), "mkdir " + dir.string());
            }
            ::chmod(dir.c_str(), 0755);
        }
    }
    clients_->start();
    if (igtl_server_) {
        igtl_server_->start();
        igtl_->on_link(driver::LinkState::Absent, false);
        igtl_->start();
    }
    receiver_->start();
    log_.daemon->info("zstard {} listening on {}", options_.release, clients_->socket_path());
    notifier_.ready("waiting for the receiver");
    arm_watchdog();
}

void Service::stop() {
    if (stopping_) {
        return;
    }
    stopping_ = true;
    notifier_.stopping();
    watchdog_timer_.cancel();
    if (receiver_) {
        receiver_->stop();
    }
    pipeline_.flush(*this);  // strokes still waiting for rest go out, with lowered confidence
    if (self_calibration_) {
        self_calibration_->maybe_save(pipeline_, true);
    }
    proto::Device farewell = device_message();
    farewell.activated = false;
    farewell.state = "stopped";
    farewell.sensors.clear();
    clients_->stop(encode_shared(farewell));
    if (igtl_server_) {
        igtl_->stop();
        const igtl::Status bye{igtl::StatusCode::ShutDown, "SHUT_DOWN", "zstard stopping"};
        igtl_server_->stop(&bye);
    }
    if (fake_) {
        fake_->stop();
    }
    log_.daemon->info("stopped");
}

void Service::arm_watchdog() {
    const auto interval = notifier_.watchdog_interval();
    if (!interval || stopping_) {
        return;
    }
    // Ping at half the interval, and only when the loop runs (this timer fired) and the device
    // pipeline is not stuck: samples advanced, or the link is not supposed to deliver any.
    watchdog_timer_.expires_after(
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(*interval / 2));
    watchdog_timer_.async_wait([this](const boost::system::error_code& ec) {
        if (ec || stopping_) {
            return;
        }
        const std::uint64_t samples = pipeline_.stats().samples;
        const bool streaming = receiver_ && receiver_->state() == driver::LinkState::Streaming;
        if (!streaming || samples != samples_at_last_ping_) {
            notifier_.watchdog();
        } else {
            log_.daemon->warn("watchdog not pinged: streaming but no sample processed");
        }
        samples_at_last_ping_ = samples;
        arm_watchdog();
    });
}

// --- receiver events
// ------------------------------------------------------------------------------

void Service::on_state(driver::LinkState state, std::string_view reason) {
    notifier_.status(std::string("receiver ") + std::string(driver::to_string(state)));
    // One DEVICE event per link state change, made by the function that answers ?DEVICES; and
    // after the receiver's own state moved: so it says what ?DEVICES; would say now. (Connect
    // and loss are state changes too: opening and absent.) The farewell covers stopping.
    if (!stopping_) {
        publish_device();
    }
    if (igtl_) {
        igtl_->on_link(state, connected_);
    }
    static_cast<void>(reason);
}

void Service::on_sensor(const driver::SensorInfo& info) {
    log_.daemon->info("sensor {}: K 0 g [{} {} {}], 1 g [{} {} {}]{}",
                      info.index,
                      info.calibration.zero_g[0],
                      info.calibration.zero_g[1],
                      info.calibration.zero_g[2],
                      info.calibration.one_g[0],
                      info.calibration.one_g[1],
                      info.calibration.one_g[2],
                      info.calibration.from_device ? "" : " (default)");
}

void Service::on_connected(const std::string& path) {
    connected_ = true;  // the DEVICE event follows with the state (handshaking)
    log_.daemon->info("receiver connected on {}", path);
    if (igtl_) {
        igtl_->on_connected();
    }
}

void Service::on_disconnected(const std::error_code& ec, std::string_view reason) {
    // The DEVICE event follows with the state (absent), after the strokes flushed here.
    connected_ = false;
    pipeline_.flush(*this);  // a stroke cut by the unplug still gets a (low-confidence) result
    log_.daemon->warn("receiver lost: {} ({})", reason, ec.message());
    if (igtl_) {
        igtl_->on_link(driver::LinkState::Absent, false);
    }
}

// --- pipeline events
// -------------------------------------------------------------------------------

// The pipeline's event stream has two outputs, each a sink of it: OpenIGTLink (IgtlOutput) and
// the Unix-socket clients (ClientServer, where each client's WATCH policy is the one filter).
// One visit here picks the typed adapter and the fan-out class of each event.
void Service::on_event(const core::Event& event) {
    if (igtl_) {
        igtl_->on_event(event);  // strokes go out below, after their Unix-socket line is made
    }
    std::visit([this](const auto& e) { publish(e); }, event);
}

void Service::publish(const core::SampleOut& sample) {
    const proto::Sample& message = *(last_sample_[sample.sensor & 15U] = to_proto(sample));
    if (clients_->client_count() == 0) {
        return;  // kept for POLL; nobody to serialise for
    }
    clients_->publish(OutboundMessage{
        encode_shared(message), nullptr, MessageKind::Sample, sample.sensor, sample.t_s});
}

void Service::publish(const core::PositionUpdate& position) {
    const proto::Position& message = *(last_position_[position.sensor & 15U] = to_proto(position));
    if (clients_->client_count() == 0) {
        return;
    }
    clients_->publish(OutboundMessage{
        encode_shared(message), nullptr, MessageKind::Position, position.sensor, position.t_s});
}

void Service::publish(const core::StrokeStarted& start) {
    clients_->publish(OutboundMessage{encode_shared(to_proto(start)),
                                      nullptr,
                                      MessageKind::StrokeStart,
                                      start.sensor,
                                      start.t_s});
}

void Service::publish(const core::GapFilled& gap) {
    clients_->publish(
        OutboundMessage{encode_shared(to_proto(gap)), nullptr, MessageKind::Gap, gap.sensor, 0});
}

void Service::publish(const core::StrokeEnded& ended) {
    const auto& result = ended.result;
    ++strokes_;
    if (self_calibration_) {
        // After each stroke: a calibration that engaged is saved at once, new rests at most once
        // a minute (and at stop).
        self_calibration_->maybe_save(pipeline_);
    }
    proto::Stroke stroke = to_proto(ended);
    stroke.time = iso8601_now();
    auto with_path = encode_shared(stroke);
    stroke.path.reset();
    auto without_path = encode_shared(stroke);
    if (igtl_) {
        igtl_->on_stroke(result, *without_path);
    }
    stroke_history_.add(result.sensor, with_path, without_path);  // shared, not copied
    clients_->publish(OutboundMessage{std::move(with_path),
                                      std::move(without_path),
                                      MessageKind::Stroke,
                                      result.sensor,
                                      result.t_end});
}

// --- requests
// --------------------------------------------------------------------------------------

proto::Version Service::version() {
    return proto::Version{options_.release, proto::kProtoMajor, proto::kProtoMinor};
}

proto::Device Service::device_message() const {
    proto::Device d;
    d.path = device_path();
    d.state = receiver_ ? std::string(driver::to_string(receiver_->state())) : "stopped";
    d.activated = connected_ && receiver_ && is_active(receiver_->state());
    d.mode16 = options_.receiver.protocol.mode16;
    if (d.activated) {  // the sensors of this connection, once known (not a previous one's)
        const auto mask = receiver_->protocol().streaming_mask();
        for (unsigned i = 0; i < kMaxSensors; ++i) {
            if (((mask >> i) & 1U) != 0) {
                d.sensors.push_back(i);
            }
        }
    }
    if (usb_ != nullptr && !usb_->last_found().tty.empty()) {
        const auto& u = usb_->last_found();
        d.vendor_id = u.vendor_id;
        d.product_id = u.product_id;
        if (!u.serial.empty()) {
            d.serial = u.serial;
        }
        d.usb_port = u.port_path;
    }
    return d;
}

void Service::publish_device() {
    clients_->publish(
        OutboundMessage{encode_shared(device_message()), nullptr, MessageKind::Device, -1, 0});
}

proto::Devices Service::devices() {
    return proto::Devices{{device_message()}};
}

proto::Status Service::status() {
    proto::Status s;
    if (receiver_) {
        const auto& d = receiver_->protocol().decoder_stats();
        const auto& f = receiver_->framer_stats();
        // A polled reading (`v`, polling mode) is one frame of one sample.
        const std::uint64_t polled = receiver_->protocol_stats().polled_samples;
        s.frames = d.frames + polled;
        s.samples = d.samples + polled;
        s.lost_frames = d.lost_frames;
        s.lost_samples = d.lost_samples;
        s.parse_errors = f.invalid_frames + f.truncated_frames;
        s.bytes_discarded = f.bytes_discarded;
        s.reconnects = receiver_->stats().disconnects;
    }
    s.strokes = strokes_;
    if (igtl_server_) {
        s.igtl_clients = igtl_server_->client_count();
    }
    if (receiver_ && !options_.receiver.record_path.empty()) {
        const driver::RecordingState r = receiver_->recording();
        s.recording = proto::Recording{r.active, r.path, r.bytes, r.stopped_reason};
    }
    s.self_calibration = to_proto_self_calibration(pipeline_);
    if (s.self_calibration && self_calibration_) {
        s.self_calibration->file = self_calibration_->path();
        s.self_calibration->file_error = self_calibration_->error();
    }
    return s;
}

std::string Service::status_summary() {
    const proto::Status s = status();
    std::string line = fmt::format(
        "status: receiver {} on {}; frames {}, samples {}, lost {} frames / {} samples, {} parse "
        "errors, {} bytes discarded, {} reconnects; {} strokes; {} clients ({} dropped)",
        receiver_ ? driver::to_string(receiver_->state()) : std::string_view("stopped"),
        device_path(),
        s.frames,
        s.samples,
        s.lost_frames,
        s.lost_samples,
        s.parse_errors,
        s.bytes_discarded,
        s.reconnects,
        s.strokes,
        clients_->client_count(),
        clients_->stats().disconnected_overflow + clients_->stats().disconnected_bad);
    if (igtl_server_) {
        line += fmt::format("; {} OpenIGTLink clients", igtl_server_->client_count());
    }
    return line;
}

bool Service::reopen_recording() {
    if (!receiver_ || options_.receiver.record_path.empty()) {
        return false;
    }
    receiver_->reopen_recording();
    return true;
}

StrokeHistoryReply Service::strokes(const proto::StrokesRequest& request) {
    return stroke_history_.select(request);
}

proto::Poll Service::poll() {
    proto::Poll p;
    p.time =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    for (const auto& s : last_sample_) {
        if (s) {
            p.samples.push_back(*s);
        }
    }
    for (const auto& pos : last_position_) {
        if (pos) {
            p.positions.push_back(*pos);
        }
    }
    return p;
}

}  // namespace zstar::daemon
