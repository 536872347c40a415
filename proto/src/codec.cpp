// JSON encoding of protocol messages with nlohmann-json.
#include "zstar/proto/codec.hpp"

#include <cstdint>
#include <string>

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
    if (m.uncertainty) {
        j["uncertainty"] = *m.uncertainty;  // 1.5
    }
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
    json j = {
        {"class", "GAP"}, {"sensor", m.sensor}, {"first_seq", m.first_seq}, {"samples", m.samples}};
    if (!m.filled) {
        j["filled"] = false;  // 1.3; absent means filled, as every GAP was before
    }
    return j;
}

json to_json(const Error& m) {
    return {{"class", "ERROR"}, {"message", m.message}};
}

json to_json(const Watch& m) {
    return {{"class", "WATCH"},
            {"enable", m.enable},
            {"samples", m.samples},
            {"positions", m.positions},
            {"strokes", m.strokes},
            {"sensor", m.sensor},
            {"rate", m.rate},
            {"path", m.path}};
}

/// USB IDs print as lsusb does: four lower-case hex digits.
std::string hex4(std::uint16_t v) {
    static constexpr char kDigits[] = "0123456789abcdef";
    std::string s(4, '0');
    for (int i = 3; i >= 0; --i) {
        s[static_cast<std::size_t>(i)] = kDigits[v & 0xFU];
        v = static_cast<std::uint16_t>(v >> 4U);
    }
    return s;
}

json to_json(const Device& m) {
    json j = {
        {"class", "DEVICE"}, {"path", m.path}, {"activated", m.activated}, {"state", m.state}};
    if (m.vendor_id) {
        j["vendor_id"] = hex4(*m.vendor_id);
    }
    if (m.product_id) {
        j["product_id"] = hex4(*m.product_id);
    }
    if (m.serial) {
        j["serial"] = *m.serial;
    }
    if (m.usb_port) {
        j["usb_port"] = *m.usb_port;
    }
    j["sensors"] = m.sensors;
    j["mode16"] = m.mode16;
    return j;
}

json to_json(const Devices& m) {
    json devices = json::array();
    for (const auto& d : m.devices) {
        devices.push_back(to_json(d));
    }
    return {{"class", "DEVICES"}, {"devices", std::move(devices)}};
}

json to_json(const Status& m) {
    json clients = json::array();
    for (const auto& c : m.per_client) {
        clients.push_back({{"id", c.id},
                           {"sent", c.sent},
                           {"dropped", c.dropped},
                           {"skipped", c.skipped},
                           {"queued_bytes", c.queued_bytes}});
    }
    json j = {{"class", "STATUS"},
              {"frames", m.frames},
              {"samples", m.samples},
              {"lost_frames", m.lost_frames},
              {"lost_samples", m.lost_samples},
              {"parse_errors", m.parse_errors},
              {"bytes_discarded", m.bytes_discarded},
              {"reconnects", m.reconnects},
              {"strokes", m.strokes},
              {"clients", m.clients},
              {"clients_dropped", m.clients_dropped},
              {"per_client", std::move(clients)},
              {"queued_bytes", m.queued_bytes},
              {"requests_limited", m.requests_limited}};
    if (m.igtl_clients) {
        j["igtl_clients"] = *m.igtl_clients;
    }
    if (m.recording) {
        json r = {{"active", m.recording->active},
                  {"path", m.recording->path},
                  {"bytes", m.recording->bytes}};
        if (!m.recording->stopped.empty()) {
            r["stopped"] = m.recording->stopped;
        }
        j["recording"] = std::move(r);
    }
    return j;
}

json to_json(const Poll& m) {
    json samples = json::array();
    for (const auto& s : m.samples) {
        samples.push_back(to_json(s));
    }
    json positions = json::array();
    for (const auto& p : m.positions) {
        positions.push_back(to_json(p));
    }
    return {{"class", "POLL"},
            {"time", m.time},
            {"samples", std::move(samples)},
            {"positions", std::move(positions)}};
}

json to_json(const Strokes& m) {
    return {{"class", "STROKES"}, {"count", m.count}, {"limit", m.limit}};
}

}  // namespace

std::string encode(const Message& message) {
    std::string line = std::visit([](const auto& m) { return to_json(m); }, message)
                           .dump(-1, ' ', false, json::error_handler_t::replace);
    line.push_back('\n');
    return line;
}

const char* class_name(const Message& message) noexcept {
    static constexpr const char* kNames[] = {"VERSION",
                                             "SAMPLE",
                                             "STROKE_START",
                                             "POSITION",
                                             "STROKE",
                                             "GAP",
                                             "ERROR",
                                             "WATCH",
                                             "DEVICE",
                                             "DEVICES",
                                             "STATUS",
                                             "POLL",
                                             "STROKES"};
    return kNames[message.index()];
}

}  // namespace zstar::proto
