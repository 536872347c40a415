// JSON encoding of protocol messages with nlohmann-json.
#include "zstar/proto/codec.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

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
    if (m.covariance) {
        j["covariance"] = *m.covariance;  // 1.7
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
    if (m.self_calibration) {  // 1.6
        const SelfCalibration& sc = *m.self_calibration;
        json sensors = json::array();
        for (const SensorSelfCalibration& e : sc.sensors) {
            sensors.push_back({{"sensor", e.sensor},
                               {"state", e.state},
                               {"applied", e.applied},
                               {"rests", e.rests},
                               {"rests_needed", e.rests_needed},
                               {"rejected", e.rejected},
                               {"spread", e.spread},
                               {"spread_needed", e.spread_needed},
                               {"confidence", e.confidence},
                               {"residual_before", e.residual_before},
                               {"residual_after", e.residual_after},
                               {"residual_heldout", e.residual_heldout},
                               {"bias", e.bias},
                               {"scale", e.scale},
                               {"cross", e.cross}});
        }
        json o = {{"mode", sc.mode}, {"file", sc.file}};
        if (!sc.file_error.empty()) {
            o["file_error"] = sc.file_error;
        }
        o["sensors"] = std::move(sensors);
        j["self_calibration"] = std::move(o);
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

/// The messages the daemon publishes per sample and per stroke, written straight into the line
/// instead of through a json tree (an allocation per field; the JSON was a twentieth of
/// zstar-replay's time). The bytes are those of to_json(m).dump(-1, ' ', false, replace): the
/// same field order, nlohmann's own float formatting (detail::to_chars, "null" for NaN and
/// infinity), integers and booleans as it prints them. Strings are copied only when no byte
/// needs escaping or UTF-8 checking (printable ASCII without '"' and '\\'); for any other string
/// the writer gives up and encode() takes the json path. codec_test compares both.
class LineWriter {
public:
    explicit LineWriter(std::string& out)
        : out_(out) {}

    void raw(std::string_view text) { out_.append(text); }
    void key(std::string_view name) {
        out_.push_back(',');
        out_.push_back('"');
        out_.append(name);
        out_.append("\":");
    }
    void number(double x) {
        if (!std::isfinite(x)) {
            out_.append("null");
            return;
        }
        std::array<char, 64> buffer{};  // the size of nlohmann's serializer buffer
        char* end = nlohmann::detail::to_chars(buffer.data(), buffer.data() + buffer.size(), x);
        out_.append(buffer.data(), static_cast<std::size_t>(end - buffer.data()));
    }
    void number(std::uint64_t v) {
        std::array<char, 24> buffer{};
        const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), v);
        out_.append(buffer.data(), static_cast<std::size_t>(result.ptr - buffer.data()));
    }
    void boolean(bool b) { out_.append(b ? "true" : "false"); }
    /// `,"name":value` for a number.
    template <typename Number>
    void field(std::string_view name, Number value) {
        key(name);
        number(value);
    }
    void array3(const std::array<double, 3>& v) {
        out_.push_back('[');
        number(v[0]);
        out_.push_back(',');
        number(v[1]);
        out_.push_back(',');
        number(v[2]);
        out_.push_back(']');
    }
    /// False (nothing written) for a string the json path must escape or check.
    [[nodiscard]] bool string(std::string_view text) {
        for (const char c : text) {
            const auto b = static_cast<unsigned char>(c);
            if (b < 0x20U || b > 0x7EU || c == '"' || c == '\\') {
                return false;
            }
        }
        out_.push_back('"');
        out_.append(text);
        out_.push_back('"');
        return true;
    }

private:
    std::string& out_;
};

bool write_fields(LineWriter& w, const Sample& m) {
    w.raw("{\"class\":\"SAMPLE\"");
    w.field("sensor", std::uint64_t{m.sensor});
    w.field("t", m.t);
    w.key("acc");
    w.array3(m.acc);
    w.field("buttons", std::uint64_t{m.buttons});
    if (m.interpolated) {
        w.key("interpolated");
        w.boolean(true);
    }
    return true;
}

bool write_fields(LineWriter& w, const StrokeStart& m) {
    w.raw("{\"class\":\"STROKE_START\"");
    w.field("sensor", std::uint64_t{m.sensor});
    w.field("stroke", std::uint64_t{m.stroke});
    w.field("t", m.t);
    return true;
}

bool write_fields(LineWriter& w, const Position& m) {
    w.raw("{\"class\":\"POSITION\"");
    w.field("sensor", std::uint64_t{m.sensor});
    w.field("stroke", std::uint64_t{m.stroke});
    w.field("t", m.t);
    w.key("position");
    w.array3(m.position);
    w.key("provisional");
    w.boolean(m.provisional);
    return true;
}

bool write_fields(LineWriter& w, const Stroke& m) {
    w.raw("{\"class\":\"STROKE\"");
    w.field("sensor", std::uint64_t{m.sensor});
    w.field("stroke", std::uint64_t{m.stroke});
    w.field("t_start", m.t_start);
    w.field("t_end", m.t_end);
    w.field("press", m.press);
    w.field("release", m.release);
    w.key("displacement");
    w.array3(m.displacement);
    w.field("distance", m.distance);
    w.field("confidence", m.confidence);
    w.key("reasons");
    w.raw("[");
    for (std::size_t i = 0; i < m.reasons.size(); ++i) {
        if (i > 0) {
            w.raw(",");
        }
        if (!w.string(m.reasons[i])) {
            return false;
        }
    }
    w.raw("]");
    if (m.uncertainty) {
        w.field("uncertainty", *m.uncertainty);
    }
    if (m.covariance) {
        w.key("covariance");
        w.array3(*m.covariance);
    }
    if (m.time) {
        w.key("time");
        if (!w.string(*m.time)) {
            return false;
        }
    }
    if (m.path) {
        w.key("path");
        w.raw("[");
        for (std::size_t i = 0; i < m.path->size(); ++i) {
            const PathPoint& p = (*m.path)[i];
            w.raw(i > 0 ? ",[" : "[");
            w.number(p.t);
            w.raw(",");
            w.number(p.p[0]);
            w.raw(",");
            w.number(p.p[1]);
            w.raw(",");
            w.number(p.p[2]);
            w.raw("]");
        }
        w.raw("]");
    }
    return true;
}

bool write_fields(LineWriter& w, const Gap& m) {
    w.raw("{\"class\":\"GAP\"");
    w.field("sensor", std::uint64_t{m.sensor});
    w.field("first_seq", m.first_seq);
    w.field("samples", m.samples);
    if (!m.filled) {
        w.key("filled");
        w.boolean(false);
    }
    return true;
}

/// The other messages (replies, a few per request) go through the json tree.
template <typename M>
bool write_fields(LineWriter& /*w*/, const M& /*m*/) {
    return false;
}

}  // namespace

std::string encode(const Message& message) {
    {
        std::string line;
        LineWriter writer(line);
        if (std::visit([&](const auto& m) { return write_fields(writer, m); }, message)) {
            line.append("}\n");
            return line;
        }
    }
    return encode_json(message);
}

std::string encode_json(const Message& message) {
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
