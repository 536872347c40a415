// JSON encoding of protocol messages with nlohmann-json.
#include "zstar/proto/codec.hpp"

#include <nlohmann/json.hpp>

namespace zstar::proto {
namespace {

// ordered_json keeps "class" first and the fields in the order PROTOCOL.md lists them.
using json = nlohmann::ordered_json;

json to_json(const Version& m) {
    return {{"class", "VERSION"},
            {"release", m.release},
            {"proto_major", m.proto_major},
            {"proto_minor", m.proto_minor}};
}

json to_json(const Sample& m) {
    json j = {{"class", "SAMPLE"},
              {"sensor", m.sensor},
              {"t", m.t},
              {"acc", m.acc},
              {"buttons", m.buttons}};
    if (m.interpolated) {
        j["interpolated"] = true;
    }
    return j;
}

json to_json(const StrokeStart& m) {
    return {{"class", "STROKE_START"}, {"sensor", m.sensor}, {"stroke", m.stroke}, {"t", m.t}};
}

json to_json(const Position& m) {
    return {{"class", "POSITION"},
            {"sensor", m.sensor},
            {"stroke", m.stroke},
            {"t", m.t},
            {"position", m.position},
            {"provisional", m.provisional}};
}

json to_json(const Stroke& m) {
    json j = {{"class", "STROKE"},
              {"sensor", m.sensor},
              {"stroke", m.stroke},
              {"t_start", m.t_start},
              {"t_end", m.t_end},
              {"press", m.press},
              {"release", m.release},
              {"displacement", m.displacement},
              {"distance", m.distance},
              {"confidence", m.confidence},
              {"reasons", m.reasons}};
    if (m.time) {
        j["time"] = *m.time;
    }
    if (m.path) {
        json path = json::array();
        for (const auto& p : *m.path) {
            path.push_back({p.t, p.p[0], p.p[1], p.p[2]});
        }
        j["path"] = std::move(path);
    }
    return j;
}

json to_json(const Gap& m) {
    return {
        {"class", "GAP"}, {"sensor", m.sensor}, {"first_seq", m.first_seq}, {"samples", m.samples}};
}

json to_json(const Error& m) {
    return {{"class", "ERROR"}, {"message", m.message}};
}

}  // namespace

std::string encode(const Message& message) {
    std::string line = std::visit([](const auto& m) { return to_json(m); }, message)
                           .dump(-1, ' ', false, json::error_handler_t::replace);
    line.push_back('\n');
    return line;
}

const char* class_name(const Message& message) noexcept {
    static constexpr const char* kNames[] = {
        "VERSION", "SAMPLE", "STROKE_START", "POSITION", "STROKE", "GAP", "ERROR"};
    return kNames[message.index()];
}

}  // namespace zstar::proto
