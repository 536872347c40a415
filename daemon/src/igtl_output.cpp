// IgtlOutput: pipeline events -> poses, strings and states for the OpenIGTLink server.
#include "igtl_output.hpp"

#include <stdexcept>

namespace zstar::daemon {
namespace {

/// Slack on the rate limit, seconds of device time (as for the Unix socket's WATCH rate).
constexpr double kRateEpsilon = 1e-4;

double wall_seconds() {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch())
        .count();
}

igtl::Pose pose_of(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& position_m) {
    igtl::Pose p;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            p.rotation[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)] = rotation(r, c);
        }
        p.translation_mm[static_cast<std::size_t>(r)] = position_m(r) * 1000.0;  // OpenIGTLink: mm
    }
    return p;
}

igtl::Status status_of(driver::LinkState state, bool connected) {
    using driver::LinkState;
    using igtl::StatusCode;
    switch (state) {
        case LinkState::Streaming:
        case LinkState::Polling:
            if (connected) {
                return {StatusCode::Ok,
                        "",
                        std::string("receiver ") + std::string(driver::to_string(state))};
            }
            break;
        case LinkState::Stale:
            return {StatusCode::TimeOut, "TIME_OUT", "receiver stale: no frames arriving"};
        case LinkState::Opening:
        case LinkState::Handshaking:
        case LinkState::Configuring:
            return {StatusCode::NotReady,
                    "NOT_READY",
                    std::string("receiver ") + std::string(driver::to_string(state))};
        case LinkState::NoSensors:
            return {StatusCode::NotPresent, "NOT_PRESENT", "receiver answers, no sensor awake"};
        case LinkState::Stopped:
            return {StatusCode::ShutDown, "SHUT_DOWN", "zstard stopping"};
        case LinkState::Absent:
            break;
    }
    return {StatusCode::NotPresent, "NOT_PRESENT", "no receiver"};
}

}  // namespace

IgtlOutput::IgtlOutput(boost::asio::any_io_executor executor,
                       IgtlServer& server,
                       IgtlOutputOptions options)
    : executor_(std::move(executor))
    , server_(server)
    , options_(std::move(options))
    , resend_timer_(executor_) {
    for (unsigned i = 0; i < sensors_.size(); ++i) {
        sensors_[i].tool = igtl::expand_device_name(options_.tool_name, i);
        sensors_[i].stroke = igtl::expand_device_name(options_.stroke_name, i);
    }
}

void IgtlOutput::start() {
    arm_resend();
}

void IgtlOutput::stop() {
    stopped_ = true;
    resend_timer_.cancel();
}

IgtlOutput::SensorState& IgtlOutput::sensor(unsigned index) {
    return sensors_[index % sensors_.size()];
}

igtl::Timestamp IgtlOutput::host_time(SensorState& s, double device_t) {
    if (!s.offset_s) {
        s.offset_s = wall_seconds() - device_t;
    }
    return igtl::to_timestamp(device_t + *s.offset_s);
}

void IgtlOutput::on_connected() {
    // The device clock and the pipeline's stroke numbers start again; the held pose stays.
    for (auto& s : sensors_) {
        s.offset_s.reset();
        s.in_stroke = false;
        s.live_stroke = s.previous_stroke = s.measured_stroke = 0;
    }
}

void IgtlOutput::on_event(const core::Event& event) {
    if (const auto* sample = std::get_if<core::SampleOut>(&event)) {
        static_cast<void>(host_time(sensor(sample->sensor), sample->t_s));  // fixes the offset
        return;
    }
    if (const auto* start = std::get_if<core::StrokeStarted>(&event)) {
        enter_stroke(sensor(start->sensor), start->stroke);
        return;
    }
    if (const auto* p = std::get_if<core::PositionUpdate>(&event)) {
        SensorState& s = sensor(p->sensor);
        enter_stroke(s, p->stroke);
        s.live_attitude = pose_of(p->nav_from_body, Eigen::Vector3d::Zero());
        if (options_.rate_hz > 0 &&
            p->t_s - s.last_sent_t < 1.0 / options_.rate_hz - kRateEpsilon) {
            return;
        }
        s.last_sent_t = p->t_s;
        server_.publish_pose(p->sensor % IgtlServer::kMaxTools,
                             s.tool,
                             pose_of(p->nav_from_body, p->position_m),
                             host_time(s, p->t_s));
    }
}

void IgtlOutput::enter_stroke(SensorState& s, std::uint32_t stroke) {
    if ((stroke == s.live_stroke && s.in_stroke) || stroke == s.measured_stroke) {
        return;  // nothing new (a cut stroke's late positions do not reopen it)
    }
    if (stroke != s.live_stroke) {
        s.previous_stroke = s.live_stroke;
        s.previous_attitude = s.live_attitude;
        s.live_stroke = stroke;
        s.live_attitude = igtl::Pose{};
    }
    s.in_stroke = true;
    s.last_sent_t = -1e300;
}

void IgtlOutput::on_stroke(const core::StrokeResult& result, const std::string& stroke_line) {
    SensorState& s = sensor(result.sensor);
    igtl::Pose final_pose;
    s.measured_stroke = result.stroke;
    if (result.stroke == s.live_stroke) {
        final_pose = s.live_attitude;
        s.in_stroke = false;  // measured: the re-sends of the held pose start
    } else if (result.stroke == s.previous_stroke) {
        final_pose = s.previous_attitude;  // the next stroke is already live: keep it so
    }
    for (std::size_t i = 0; i < 3; ++i) {
        final_pose.translation_mm[i] = result.displacement_m(static_cast<Eigen::Index>(i)) * 1000.0;
    }
    s.held = final_pose;
    s.held_ts = host_time(s, result.t_end);
    server_.publish_pose(result.sensor % IgtlServer::kMaxTools, s.tool, final_pose, s.held_ts);
    std::string text = stroke_line;
    while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) {
        text.pop_back();
    }
    server_.publish_string(s.stroke, text, s.held_ts);
}

void IgtlOutput::on_link(driver::LinkState state, bool connected) {
    const igtl::Status status = status_of(state, connected);
    if (last_code_ == status.code && last_message_ == status.message) {
        return;
    }
    last_code_ = status.code;
    last_message_ = status.message;
    server_.publish_status(status, igtl::to_timestamp(wall_seconds()));
}

void IgtlOutput::arm_resend() {
    if (stopped_ || options_.resend_interval.count() <= 0) {
        return;
    }
    resend_timer_.expires_after(options_.resend_interval);
    resend_timer_.async_wait([this](const boost::system::error_code& ec) {
        if (ec || stopped_) {
            return;
        }
        for (unsigned i = 0; i < sensors_.size(); ++i) {
            SensorState& s = sensors_[i];
            if (s.held && !s.in_stroke) {
                server_.publish_pose(i, s.tool, *s.held, s.held_ts);
            }
        }
        arm_resend();
    });
}

}  // namespace zstar::daemon
