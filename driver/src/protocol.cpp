// Receiver session state machine (docs/receiver-protocol.md section 9 start-up, section 5
// streaming).
#include "zstar/driver/protocol.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

#include "zstar/driver/error.hpp"

namespace zstar::driver {
namespace {

std::int16_t be16(const Reply& r, std::size_t at) {
    return static_cast<std::int16_t>(
        static_cast<std::uint16_t>((r.bytes[at] << 8U) | r.bytes[at + 1]));
}

HostWatch::Time host_time(Clock::time_point now) noexcept {
    return std::chrono::duration_cast<HostWatch::Time>(now.time_since_epoch());
}

}  // namespace

FramerConfig framer_config(const ReceiverConfig& config) noexcept {
    FramerConfig f;
    f.sample_msb_first = config.sample_msb_first;
    f.strict_manage_byte = config.strict_manage_byte;
    return f;
}

std::string_view to_string(LinkState state) noexcept {
    switch (state) {
        case LinkState::Absent:
            return "absent";
        case LinkState::Opening:
            return "opening";
        case LinkState::Handshaking:
            return "handshaking";
        case LinkState::Configuring:
            return "configuring";
        case LinkState::NoSensors:
            return "no-sensors";
        case LinkState::Streaming:
            return "streaming";
        case LinkState::Polling:
            return "polling";
        case LinkState::Stale:
            return "stale";
        case LinkState::Stopped:
            return "stopped";
    }
    return "unknown";
}

ReceiverProtocol::ReceiverProtocol(ReceiverConfig config,
                                   ProtocolListener& link,
                                   SampleSink& samples)
    : config_(std::move(config))
    , link_(link)
    , samples_(samples)
    , framer_(framer_config(config_))
    , decoder_(config_)
    , watch_(HostWatch::away_after(config_)) {}

void ReceiverProtocol::start(Clock::time_point now) {
    framer_.reset();
    failure_.clear();
    output_.clear();
    reply_deadline_.reset();
    connected_mask_ = 0;
    stream_mask_ = 0;
    sensor_cursor_ = 0;
    burst_attempts_ = 0;
    got_frame_ = false;
    poll_seq_.fill(0);
    focused_ = false;
    decoder_.reset(decoder_.epoch() + 1);
    epoch_start_ = now;
    watch_.reset(host_time(now));
    for (unsigned i = 0; i < sensors_.size(); ++i) {
        sensors_[i] = SensorInfo{};
        sensors_[i].index = static_cast<std::uint8_t>(i);
        sensors_[i].calibration = default_calibration(config_);
    }
    // A new session starts from a just-opened port, whatever state the last one ended in (a
    // session that failed while handshaking must still report handshaking again).
    state_ = LinkState::Opening;
    set_state(LinkState::Handshaking, "port open");
    // A stick left in burst mode by a previous session keeps streaming: stop it, then let the
    // queued frames drain before any fixed-length reply is expected.
    const Command stop = command::stop_burst();
    output_.insert(output_.end(), stop.wire().begin(), stop.wire().end());
    ++stats_.commands_sent;
    step_ = Step::Draining;
    step_deadline_ = now + config_.drain_after_stop;
}

void ReceiverProtocol::send(const Command& cmd, Clock::time_point now) {
    assert(cmd.size > 0 && !is_forbidden_command(cmd.bytes[0]));
    pending_ = cmd;
    attempt_ = 1;
    output_.insert(output_.end(), cmd.wire().begin(), cmd.wire().end());
    ++stats_.commands_sent;
    framer_.expect_reply(cmd.reply);
    reply_deadline_ = now + config_.reply_timeout;
}

void ReceiverProtocol::retry_or_fail(Clock::time_point now) {
    ++stats_.timeouts;
    if (attempt_ < config_.attempts) {
        ++attempt_;
        ++stats_.retries;
        output_.insert(output_.end(), pending_.wire().begin(), pending_.wire().end());
        ++stats_.commands_sent;
        framer_.expect_reply(pending_.reply);
        reply_deadline_ = now + config_.reply_timeout;
        return;
    }
    std::string reason = "no reply to ";
    reason += pending_.name;
    fail(Errc::Timeout, reason);
}

void ReceiverProtocol::fail(std::error_code ec, std::string_view reason) {
    failure_ = ec;
    failure_reason_ = std::string(reason);
    step_ = Step::Idle;
    reply_deadline_.reset();
    step_deadline_.reset();
    framer_.cancel_reply();
}

void ReceiverProtocol::set_state(LinkState state, std::string_view reason) {
    if (state == state_) {
        return;
    }
    state_ = state;
    link_.on_state(state, reason);
}

void ReceiverProtocol::note_wakeup(Clock::time_point now) noexcept {
    // A pause longer than the session's timers allow means the host did not run (HostWatch).
    watch_.wake(host_time(now));
}

void ReceiverProtocol::on_bytes(std::span<const std::uint8_t> bytes, Clock::time_point now) {
    note_wakeup(now);
    if (step_ == Step::Draining || step_ == Step::Idle) {
        return;  // stale output of a previous session, flushed when the drain ends
    }
    framer_.feed(bytes);
    while (auto frame = framer_.next()) {
        if (failed()) {
            return;
        }
        if (const auto* burst = std::get_if<BurstFrame>(&*frame)) {
            handle_frame(*burst, now);
        } else if (const auto* reply = std::get_if<Reply>(&*frame)) {
            handle_reply(*reply, now);
        } else if (const auto* async = std::get_if<AsyncAnswer>(&*frame)) {
            // Only answers in the inferred layout mean anything; the framer counts the rest.
            if (async->parsed) {
                ++stats_.async_answers;
                link_.on_async(*async);
            }
        }
        // TextReply: only `I` produces text and the session does not send it.
    }
}

void ReceiverProtocol::handle_reply(const Reply& reply, Clock::time_point now) {
    reply_deadline_.reset();
    switch (step_) {
        case Step::SelectMode:
            step_ = Step::Hello;
            // `C` is a ZSTAR3-set command: it also makes legacy commands answer deterministically.
            send(command::hello(), now);
            break;
        case Step::Hello:
            set_state(LinkState::Configuring, "handshake done");
            step_ = Step::ReadConnected;
            send(command::read_connected(), now);
            break;
        case Step::ReadConnected: {
            connected_mask_ = decode_mask(reply.bytes[1], reply.bytes[2], config_.mask_msb_first);
            stream_mask_ = static_cast<std::uint16_t>(connected_mask_ & config_.sensor_mask);
            if (stream_mask_ == 0) {
                // Sensor boards sleep until moved or switched on: keep asking, do not fail.
                set_state(LinkState::NoSensors, "no sensor connected");
                step_deadline_ = now + config_.no_sensor_retry;
                return;
            }
            sensor_cursor_ = 0;
            next_sensor_step(now);
            break;
        }
        case Step::Focus:
            if (config_.read_identification) {
                step_ = Step::Identify;
                send(command::identify(), now);
            } else {
                step_ = Step::Calibrate;
                send(command::calibration(config_.mode16), now);
            }
            break;
        case Step::Identify: {
            auto& info = sensors_[sensor_cursor_];
            for (std::size_t i = 0; i < info.identification.size(); ++i) {
                info.identification[i] = reply.bytes[i];
            }
            info.identified = true;
            step_ = Step::Calibrate;
            send(command::calibration(config_.mode16), now);
            break;
        }
        case Step::Calibrate:
            decode_calibration(reply);
            link_.on_sensor(sensors_[sensor_cursor_]);
            ++sensor_cursor_;
            next_sensor_step(now);
            break;
        case Step::StartBurst:
            step_ = Step::Streaming;
            if (!got_frame_) {
                step_deadline_ = now + config_.burst_start_timeout;
            }
            next_keepalive_ = now + config_.keepalive_interval;
            break;
        case Step::Keepalive:
            step_ = Step::Streaming;
            next_keepalive_ = now + config_.keepalive_interval;
            break;
        case Step::PollFocus:
            step_ = Step::Poll;
            send(command::poll_extended(), now);
            break;
        case Step::Poll:
            emit_polled(reply, now);
            step_ = Step::PollFocus;
            step_deadline_ = now + config_.poll_interval;
            break;
        default:
            ++stats_.bad_replies;  // a reply nobody asked for: the framer had no expectation
            break;
    }
}

void ReceiverProtocol::next_sensor_step(Clock::time_point now) {
    while (sensor_cursor_ < kMaxSensors &&
           ((static_cast<unsigned>(stream_mask_) >> sensor_cursor_) & 1U) == 0) {
        ++sensor_cursor_;
    }
    if (sensor_cursor_ < kMaxSensors) {
        step_ = Step::Focus;
        send(command::focus(static_cast<std::uint8_t>(sensor_cursor_), config_.index_encoding),
             now);
        return;
    }
    step_ = Step::StartBurst;
    burst_attempts_ = 1;
    send(command::start_burst(stream_mask_, config_.mask_msb_first), now);
}

void ReceiverProtocol::decode_calibration(const Reply& reply) {
    auto& info = sensors_[sensor_cursor_];
    const auto cal = parse_calibration(reply, config_.mode16);
    if (!cal) {
        ++stats_.bad_replies;
        info.calibration = default_calibration(config_);
        return;
    }
    info.calibration = *cal;
    decoder_.set_calibration(info.index, *cal);
}

void ReceiverProtocol::handle_frame(const BurstFrame& frame, Clock::time_point now) {
    if (step_ != Step::StartBurst && step_ != Step::Streaming && step_ != Step::Keepalive) {
        return;  // frames queued before the stop, or while polling: not this session's data
    }
    if (((static_cast<unsigned>(stream_mask_) >> frame.sensor) & 1U) == 0) {
        ++stats_.unexpected_sensor_frames;
        return;
    }
    if (!decoder_.decode(frame, samples_, watch_.since_last(frame.sensor, host_time(now)))) {
        return;
    }
    watch_.accepted(frame.sensor, host_time(now));
    got_frame_ = true;
    last_frame_ = now;
    next_rearm_ = now + config_.rearm_after;
    if (step_ == Step::Streaming) {
        step_deadline_.reset();  // the burst started
    }
    set_state(LinkState::Streaming, "frames arriving");
}

void ReceiverProtocol::poll_next(Clock::time_point now) {
    unsigned next = sensor_cursor_;
    for (std::size_t tries = 0; tries < kMaxSensors; ++tries) {
        next = (next + 1) % kMaxSensors;
        if (((static_cast<unsigned>(stream_mask_) >> next) & 1U) != 0) {
            break;
        }
    }
    const bool refocus = next != sensor_cursor_ || !focused_;
    sensor_cursor_ = next;
    step_deadline_.reset();
    if (refocus) {
        focused_ = true;
        step_ = Step::PollFocus;
        send(command::focus(static_cast<std::uint8_t>(next), config_.index_encoding), now);
    } else {
        step_ = Step::Poll;
        send(command::poll_extended(), now);
    }
}

void ReceiverProtocol::emit_polled(const Reply& reply, Clock::time_point now) {
    static constexpr std::array<std::pair<std::size_t, char>, 6> kLetters{
        {{0, 'x'}, {3, 'y'}, {6, 'z'}, {9, 's'}, {11, 't'}, {14, 'b'}}};
    for (const auto& [at, letter] : kLetters) {
        if (reply.bytes[at] != static_cast<std::uint8_t>(letter)) {
            ++stats_.bad_replies;
            return;
        }
    }
    const auto sensor = static_cast<std::uint8_t>(sensor_cursor_);
    Sample sample;
    sample.sensor = sensor;
    sample.epoch = decoder_.epoch();
    sample.polled = true;
    sample.seq = poll_seq_[sensor]++;
    sample.device_time = std::chrono::duration_cast<std::chrono::nanoseconds>(now - epoch_start_);
    sample.frame_status = reply.bytes[10];
    sample.buttons = decoder_.map_buttons(reply.bytes[10]);
    for (unsigned axis = 0; axis < 3; ++axis) {
        sample.counts[axis] = be16(reply, axis * 3 + 1);
        // `v` always carries 16-bit values, whatever the work mode.
        sample.accel_g[axis] =
            decoder_.to_g(sample.counts[axis], axis, decoder_.calibration(sensor), true);
    }
    ++stats_.polled_samples;
    samples_.on_sample(sample);
}

void ReceiverProtocol::on_timer(Clock::time_point now) {
    note_wakeup(now);
    if (failed()) {
        return;
    }
    if (reply_deadline_ && now >= *reply_deadline_) {
        reply_deadline_.reset();
        retry_or_fail(now);
        return;
    }
    if (reply_deadline_) {
        return;  // one command outstanding: nothing else may be sent
    }
    switch (step_) {
        case Step::Draining:
            if (step_deadline_ && now >= *step_deadline_) {
                step_deadline_.reset();
                input_flush_ = true;
                framer_.reset();
                step_ = Step::SelectMode;
                send(command::select_mode(config_), now);
            }
            break;
        case Step::ReadConnected:
            if (step_deadline_ && now >= *step_deadline_) {
                step_deadline_.reset();
                send(command::read_connected(), now);
            }
            break;
        case Step::Streaming:
            if (!got_frame_) {
                if (step_deadline_ && now >= *step_deadline_) {
                    step_deadline_.reset();
                    if (burst_attempts_ < config_.burst_start_attempts) {
                        ++burst_attempts_;
                        step_ = Step::StartBurst;
                        send(command::start_burst(stream_mask_, config_.mask_msb_first), now);
                    } else if (config_.polling_fallback) {
                        set_state(LinkState::Polling, "no burst frames: polling");
                        sensor_cursor_ = 15;  // poll_next() wraps to the first enabled sensor
                        focused_ = false;
                        poll_next(now);
                    } else {
                        fail(Errc::HandshakeFailed, "no burst frames after X");
                    }
                }
                break;
            }
            if (state_ == LinkState::Streaming && now >= last_frame_ + config_.stale_after) {
                set_state(LinkState::Stale, "no frame for 3 radio periods");
            }
            if (state_ == LinkState::Stale && now >= next_rearm_) {
                // Sensor boards power down after about 2 minutes; re-arming burst mode is cheap.
                next_rearm_ = now + config_.rearm_after;
                step_ = Step::StartBurst;
                send(command::start_burst(stream_mask_, config_.mask_msb_first), now);
                break;
            }
            if (now >= next_keepalive_) {
                step_ = Step::Keepalive;
                send(command::hello(), now);
            }
            break;
        case Step::PollFocus:
        case Step::Poll:
            if (step_deadline_ && now >= *step_deadline_) {
                poll_next(now);
            }
            break;
        default:
            break;
    }
}

std::optional<Clock::time_point> ReceiverProtocol::deadline() const noexcept {
    if (failed()) {
        return std::nullopt;
    }
    if (reply_deadline_) {
        return reply_deadline_;
    }
    if (step_ == Step::Streaming && got_frame_) {
        Clock::time_point next = next_keepalive_;
        if (state_ == LinkState::Streaming) {
            next = std::min(next, last_frame_ + config_.stale_after);
        } else if (state_ == LinkState::Stale) {
            next = std::min(next, next_rearm_);
        }
        return next;
    }
    return step_deadline_;
}

std::vector<std::uint8_t> ReceiverProtocol::take_output() {
    std::vector<std::uint8_t> out;
    out.swap(output_);
    return out;
}

bool ReceiverProtocol::take_input_flush() noexcept {
    const bool flush = input_flush_;
    input_flush_ = false;
    return flush;
}

}  // namespace zstar::driver
