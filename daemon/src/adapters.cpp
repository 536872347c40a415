// Adapters between driver, core and proto types.
#include "adapters.hpp"

#include <array>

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

std::optional<proto::Message> to_proto(const core::Event& event, const EventSelection& sel) {
    if (const auto* s = std::get_if<core::SampleOut>(&event)) {
        if (!sel.samples) {
            return std::nullopt;
        }
        return proto::Sample{
            s->sensor, s->t_s, array3(s->accel_body_mps2), s->buttons, s->interpolated};
    }
    if (const auto* p = std::get_if<core::PositionUpdate>(&event)) {
        if (!sel.positions) {
            return std::nullopt;
        }
        return proto::Position{p->sensor, p->stroke, p->t_s, array3(p->position_m), true};
    }
    if (const auto* st = std::get_if<core::StrokeStarted>(&event)) {
        if (!sel.stroke_starts) {
            return std::nullopt;
        }
        return proto::StrokeStart{st->sensor, st->stroke, st->t_s};
    }
    if (const auto* g = std::get_if<core::GapFilled>(&event)) {
        if (!sel.gaps) {
            return std::nullopt;
        }
        return proto::Gap{g->sensor, g->first_seq, g->samples, g->filled};
    }
    const auto& r = std::get<core::StrokeEnded>(event).result;
    if (!sel.strokes) {
        return std::nullopt;
    }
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
    m.reasons = reason_names(r.reasons);
    if (sel.path) {
        std::vector<proto::PathPoint> path;
        path.reserve(r.path.size());
        for (const auto& p : r.path) {
            path.push_back(proto::PathPoint{p.t_s, array3(p.position_m)});
        }
        m.path = std::move(path);
    }
    return m;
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
