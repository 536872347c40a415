// Adapters between driver, core and proto types.
#include "adapters.hpp"

#include <array>
#include <utility>
#include <variant>
#include <vector>

namespace zstar::daemon {
namespace {

std::array<double, 3> array3(const Eigen::Vector3d& v) {
    return {v.x(), v.y(), v.z()};
}

}  // namespace

core::RawSample to_core(const driver::Sample& s) noexcept {
    core::RawSample r;
    r.sensor = s.sensor;
    r.seq = s.seq;
    r.t_s = static_cast<double>(s.device_time.count()) * 1e-9;
    r.accel_g = Eigen::Vector3d(s.accel_g[0], s.accel_g[1], s.accel_g[2]);
    r.counts = s.counts;
    r.buttons = s.buttons;
    return r;
}

core::GapEvent to_core(const driver::Gap& g) noexcept {
    return core::GapEvent{g.sensor, g.first_lost_seq, g.lost_samples};
}

std::vector<std::string> reason_names(core::ReasonSet reasons) {
    std::vector<std::string> names;
    for (const auto& r : core::kConfidenceReasons) {
        if (reasons.has(r.reason)) {
            names.emplace_back(r.name);
        }
    }
    return names;
}

proto::Sample to_proto(const core::SampleOut& s) {
    return proto::Sample{s.sensor, s.t_s, array3(s.accel_body_mps2), s.buttons, s.interpolated};
}

proto::Position to_proto(const core::PositionUpdate& p) {
    return proto::Position{p.sensor, p.stroke, p.t_s, array3(p.position_m), true};
}

proto::StrokeStart to_proto(const core::StrokeStarted& st) {
    return proto::StrokeStart{st.sensor, st.stroke, st.t_s};
}

proto::Gap to_proto(const core::GapFilled& g) {
    return proto::Gap{g.sensor, g.first_seq, g.samples, g.filled};
}

proto::Stroke to_proto(const core::StrokeEnded& stroke) {
    const auto& r = stroke.result;
    proto::Stroke m;
    m.sensor = r.sensor;
    m.stroke = r.stroke;
    m.t_start = r.t_start;
    m.t_end = r.t_end;
    m.press = r.press_t;
    m.release = r.release_t;
    m.displacement = array3(r.displacement_m);
    m.distance = r.distance_m;
    m.confidence = r.confidence;
    m.uncertainty = r.uncertainty_m;
    m.covariance = r.covariance_m2;
    m.reasons = reason_names(r.reasons);
    std::vector<proto::PathPoint> path;
    path.reserve(r.path.size());
    for (const auto& p : r.path) {
        path.push_back(proto::PathPoint{p.t_s, array3(p.position_m)});
    }
    m.path = std::move(path);
    return m;
}

std::optional<proto::SelfCalibration> to_proto_self_calibration(const core::Pipeline& pipeline) {
    const core::SelfCalibrationConfig& config = pipeline.config().self_calibration;
    if (config.mode == core::SelfCalibrationMode::Off) {
        return std::nullopt;
    }
    constexpr double kRadPerDeg = 3.14159265358979323846 / 180.0;
    const double g = core::kGravityMps2;
    proto::SelfCalibration out;
    out.mode = std::string(core::to_string(config.mode));
    for (std::uint8_t sensor = 0; sensor < kMaxSensors; ++sensor) {
        const core::SelfCalibrator* sc = pipeline.self_calibrator(sensor);
        if (sc == nullptr) {
            continue;
        }
        const core::SelfCalibrationReport& r = sc->report();
        proto::SensorSelfCalibration s;
        s.sensor = sensor;
        s.state = std::string(core::to_string(r.state));
        s.applied = r.engaged && pipeline.applies_self_calibration();
        s.rests = r.rests;
        s.rests_needed = config.min_rests;
        s.rejected = r.rejected;
        s.spread = r.spread_deg * kRadPerDeg;
        s.spread_needed = config.min_spread_deg * kRadPerDeg;
        s.confidence = r.confidence;
        s.residual_before = r.before_g * g;
        s.residual_after = r.after_g * g;
        s.residual_heldout = r.heldout_g * g;
        for (Eigen::Index i = 0; i < 3; ++i) {
            s.bias[static_cast<std::size_t>(i)] = r.bias_change_g(i) * g;
            s.scale[static_cast<std::size_t>(i)] = r.scale_change(i);
        }
        s.cross = r.cross_max;
        out.sensors.push_back(std::move(s));
    }
    return out;
}

proto::Message to_message(const core::Event& event) {
    return std::visit([](const auto& e) { return proto::Message{to_proto(e)}; }, event);
}

void PipelineFeeder::on_sample(const driver::Sample& sample) {
    auto& epoch = epochs_[sample.sensor & 15U];
    if (epoch != sample.epoch) {
        if (epoch != 0) {
            pipeline_.reset_sensor(sample.sensor);
        }
        epoch = sample.epoch;
    }
    pipeline_.push(to_core(sample), sink_);
}

}  // namespace zstar::daemon
