// Decoding of the daemon's lines with nlohmann-json: field-by-field, type-checked reads, where a
// field that cannot be used is treated as absent (the rules are listed at decode() in codec.hpp).
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "zstar/proto/codec.hpp"

namespace zstar::proto {
namespace {

using json = nlohmann::json;

/// `key` of the object `j`, or nullptr.
const json* field(const json& j, const char* key) {
    const auto it = j.find(key);
    return it != j.end() ? &*it : nullptr;
}

/// A JSON number as a double, finite only: encode() could not write anything else back. (The
/// parser already refuses literals beyond a double's range; this holds whatever it does.)
std::optional<double> number_of(const json& v) {
    if (!v.is_number()) {
        return std::nullopt;
    }
    const double d = v.get<double>();
    return std::isfinite(d) ? std::optional<double>(d) : std::nullopt;
}

/// A JSON integer that fits `Int`; floats never convert (no silent truncation of 1.5).
template <typename Int>
std::optional<Int> integer_of(const json& v) {
    // nlohmann keeps non-negative literals as unsigned and negative ones as signed.
    if (v.is_number_unsigned()) {
        const auto u = v.get<std::uint64_t>();
        return std::in_range<Int>(u) ? std::optional<Int>(static_cast<Int>(u)) : std::nullopt;
    }
    if (v.is_number_integer()) {
        const auto s = v.get<std::int64_t>();
        return std::in_range<Int>(s) ? std::optional<Int>(static_cast<Int>(s)) : std::nullopt;
    }
    return std::nullopt;
}

double number(const json& j, const char* key, double fallback = 0.0) {
    const json* v = field(j, key);
    return v != nullptr ? number_of(*v).value_or(fallback) : fallback;
}

template <typename Int>
Int integer(const json& j, const char* key, Int fallback = 0) {
    const json* v = field(j, key);
    return v != nullptr ? integer_of<Int>(*v).value_or(fallback) : fallback;
}

bool boolean(const json& j, const char* key, bool fallback = false) {
    const json* v = field(j, key);
    if (v == nullptr) {
        return fallback;
    }
    if (v->is_boolean()) {
        return v->get<bool>();
    }
    if (v->is_number()) {  // gpsd sends a time stamp for "activated": non-zero means yes
        return v->get<double>() != 0.0;
    }
    if (v->is_string()) {
        return !v->get_ref<const std::string&>().empty();
    }
    return fallback;
}

std::optional<std::string> optional_text(const json& j, const char* key) {
    const json* v = field(j, key);
    return v != nullptr && v->is_string() ? std::optional<std::string>(v->get<std::string>())
                                          : std::nullopt;
}

std::string text(const json& j, const char* key) {
    return optional_text(j, key).value_or(std::string{});
}

std::array<double, 3> vec3(const json& j, const char* key) {
    std::array<double, 3> out{};
    const json* v = field(j, key);
    if (v == nullptr || !v->is_array()) {
        return out;
    }
    for (std::size_t i = 0; i < out.size() && i < v->size(); ++i) {
        out[i] = number_of((*v)[i]).value_or(0.0);
    }
    return out;
}

/// The object entries of the array `key` (an absent or non-array field has none).
template <typename Decode>
auto objects(const json& j, const char* key, Decode decode_one) {
    std::vector<decltype(decode_one(j))> out;
    const json* v = field(j, key);
    if (v != nullptr && v->is_array()) {
        for (const json& entry : *v) {
            if (entry.is_object()) {
                out.push_back(decode_one(entry));
            }
        }
    }
    return out;
}

/// The daemon prints USB IDs as lsusb does ("15a2"); a plain integer is taken too.
std::optional<std::uint16_t> usb_id(const json& j, const char* key) {
    const json* v = field(j, key);
    if (v == nullptr) {
        return std::nullopt;
    }
    if (!v->is_string()) {
        return integer_of<std::uint16_t>(*v);
    }
    std::string_view s = v->get_ref<const std::string&>();
    if (s.starts_with("0x") || s.starts_with("0X")) {
        s.remove_prefix(2);
    }
    std::uint16_t id = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), id, 16);
    if (ec != std::errc{} || end != s.data() + s.size()) {
        return std::nullopt;  // empty, not hex, trailing text, or above ffff
    }
    return id;
}

Version decode_version(const json& j) {
    Version v;
    v.release = text(j, "release");
    v.proto_major = integer<int>(j, "proto_major");
    v.proto_minor = integer<int>(j, "proto_minor");
    return v;
}

Sample decode_sample(const json& j) {
    Sample s;
    s.sensor = integer<unsigned>(j, "sensor");
    s.t = number(j, "t");
    s.acc = vec3(j, "acc");
    s.buttons = integer<unsigned>(j, "buttons");
    s.interpolated = boolean(j, "interpolated");
    return s;
}

StrokeStart decode_stroke_start(const json& j) {
    StrokeStart s;
    s.sensor = integer<unsigned>(j, "sensor");
    s.stroke = integer<std::uint32_t>(j, "stroke");
    s.t = number(j, "t");
    return s;
}

Position decode_position(const json& j) {
    Position p;
    p.sensor = integer<unsigned>(j, "sensor");
    p.stroke = integer<std::uint32_t>(j, "stroke");
    p.t = number(j, "t");
    p.position = vec3(j, "position");
    p.provisional = boolean(j, "provisional", true);
    return p;
}

std::optional<PathPoint> path_point(const json& row) {
    if (!row.is_array() || row.size() < 4) {
        return std::nullopt;
    }
    const auto t = number_of(row[0]);
    const auto x = number_of(row[1]);
    const auto y = number_of(row[2]);
    const auto z = number_of(row[3]);
    if (!t || !x || !y || !z) {
        return std::nullopt;
    }
    return PathPoint{*t, {*x, *y, *z}};
}

Stroke decode_stroke(const json& j) {
    Stroke s;
    s.sensor = integer<unsigned>(j, "sensor");
    s.stroke = integer<std::uint32_t>(j, "stroke");
    s.t_start = number(j, "t_start");
    s.t_end = number(j, "t_end");
    // Without the button edges, the window is the best estimate of the time the button was held.
    s.press = number(j, "press", s.t_start);
    s.release = number(j, "release", s.t_end);
    s.displacement = vec3(j, "displacement");
    s.distance = number(j, "distance", std::hypot(s.displacement[0], s.displacement[1]));
    // No confidence given means nothing lowered it (and "reasons" lists nothing either).
    s.confidence = number(j, "confidence", 1.0);
    // 1.5: absent (an older daemon), null, negative or not a number: unknown.
    if (const json* u = field(j, "uncertainty"); u != nullptr && u->is_number()) {
        if (const double v = u->get<double>(); std::isfinite(v) && v >= 0) {
            s.uncertainty = v;
        }
    }
    // 1.7: three finite numbers that make a covariance (xx, yy >= 0, xy^2 <= xx yy), else
    // unknown.
    if (const json* c = field(j, "covariance"); c != nullptr && c->is_array() && c->size() == 3) {
        std::array<double, 3> v{};
        bool ok = true;
        for (std::size_t i = 0; i < v.size(); ++i) {
            const std::optional<double> x = number_of((*c)[i]);
            ok = ok && x && std::isfinite(*x);
            v[i] = x.value_or(0.0);
        }
        if (ok && v[0] >= 0 && v[2] >= 0 && v[1] * v[1] <= v[0] * v[2] * (1 + 1e-9)) {
            s.covariance = v;
        }
    }
    if (const json* reasons = field(j, "reasons"); reasons != nullptr && reasons->is_array()) {
        for (const json& r : *reasons) {
            if (r.is_string()) {
                s.reasons.push_back(r.get<std::string>());
            }
        }
    }
    if (const json* path = field(j, "path"); path != nullptr && path->is_array()) {
        std::vector<PathPoint> points;
        points.reserve(path->size());
        for (const json& row : *path) {
            if (const auto p = path_point(row)) {
                points.push_back(*p);
            }
        }
        s.path = std::move(points);
    }
    s.time = optional_text(j, "time");
    return s;
}

Gap decode_gap(const json& j) {
    Gap g;
    g.sensor = integer<unsigned>(j, "sensor");
    g.first_seq = integer<std::uint64_t>(j, "first_seq");
    g.samples = integer<std::uint64_t>(j, "samples");
    g.filled = boolean(j, "filled", Gap{}.filled);  // absent: filled, as before 1.3
    g.filled = boolean(j, "filled", true);
    return g;
}

Error decode_error(const json& j) {
    return Error{text(j, "message")};
}

Watch decode_watch(const json& j) {
    const Watch defaults;
    Watch w;
    w.enable = boolean(j, "enable", defaults.enable);
    w.samples = boolean(j, "samples", defaults.samples);
    w.positions = boolean(j, "positions", defaults.positions);
    w.strokes = boolean(j, "strokes", defaults.strokes);
    w.sensor = integer<int>(j, "sensor", defaults.sensor);
    w.rate = number(j, "rate", defaults.rate);
    w.path = boolean(j, "path", defaults.path);
    return w;
}

Device decode_device(const json& j) {
    Device d;
    d.path = text(j, "path");
    d.activated = boolean(j, "activated");
    d.state = text(j, "state");
    d.vendor_id = usb_id(j, "vendor_id");
    d.product_id = usb_id(j, "product_id");
    d.serial = optional_text(j, "serial");
    d.usb_port = optional_text(j, "usb_port");
    if (const json* sensors = field(j, "sensors"); sensors != nullptr && sensors->is_array()) {
        for (const json& s : *sensors) {
            if (const auto index = integer_of<unsigned>(s)) {
                d.sensors.push_back(*index);
            }
        }
    }
    d.mode16 = boolean(j, "mode16");
    return d;
}

Devices decode_devices(const json& j) {
    return Devices{objects(j, "devices", decode_device)};
}

ClientStatus decode_client_status(const json& j) {
    ClientStatus c;
    c.id = integer<std::uint64_t>(j, "id");
    c.sent = integer<std::uint64_t>(j, "sent");
    c.dropped = integer<std::uint64_t>(j, "dropped");
    c.skipped = integer<std::uint64_t>(j, "skipped");
    c.queued_bytes = integer<std::uint64_t>(j, "queued_bytes");
    return c;
}

Recording decode_recording(const json& j) {
    Recording r;
    r.active = boolean(j, "active");
    r.path = text(j, "path");
    r.bytes = integer<std::uint64_t>(j, "bytes");
    r.stopped = text(j, "stopped");
    return r;
}

SensorSelfCalibration decode_sensor_self_calibration(const json& j) {
    SensorSelfCalibration s;
    s.sensor = integer<unsigned>(j, "sensor");
    s.state = text(j, "state");
    s.applied = boolean(j, "applied");
    s.rests = integer<std::uint64_t>(j, "rests");
    s.rests_needed = integer<std::uint64_t>(j, "rests_needed");
    s.rejected = integer<std::uint64_t>(j, "rejected");
    s.spread = number(j, "spread");
    s.spread_needed = number(j, "spread_needed");
    s.confidence = number(j, "confidence");
    s.residual_before = number(j, "residual_before");
    s.residual_after = number(j, "residual_after");
    s.residual_heldout = number(j, "residual_heldout");
    s.bias = vec3(j, "bias");
    s.scale = vec3(j, "scale");
    s.cross = number(j, "cross");
    return s;
}

SelfCalibration decode_self_calibration(const json& j) {
    SelfCalibration s;
    s.mode = text(j, "mode");
    s.file = text(j, "file");
    s.file_error = text(j, "file_error");
    s.sensors = objects(j, "sensors", decode_sensor_self_calibration);
    return s;
}

Status decode_status(const json& j) {
    Status s;
    s.frames = integer<std::uint64_t>(j, "frames");
    s.samples = integer<std::uint64_t>(j, "samples");
    s.lost_frames = integer<std::uint64_t>(j, "lost_frames");
    s.lost_samples = integer<std::uint64_t>(j, "lost_samples");
    s.parse_errors = integer<std::uint64_t>(j, "parse_errors");
    s.bytes_discarded = integer<std::uint64_t>(j, "bytes_discarded");
    s.reconnects = integer<std::uint64_t>(j, "reconnects");
    s.strokes = integer<std::uint64_t>(j, "strokes");
    s.clients = integer<std::uint64_t>(j, "clients");
    s.clients_dropped = integer<std::uint64_t>(j, "clients_dropped");
    s.per_client = objects(j, "per_client", decode_client_status);
    s.queued_bytes = integer<std::uint64_t>(j, "queued_bytes");
    s.requests_limited = integer<std::uint64_t>(j, "requests_limited");
    if (const json* igtl = field(j, "igtl_clients"); igtl != nullptr) {
        s.igtl_clients = integer_of<std::uint64_t>(*igtl);
    }
    if (const json* recording = field(j, "recording");
        recording != nullptr && recording->is_object()) {
        s.recording = decode_recording(*recording);
    }
    if (const json* sc = field(j, "self_calibration"); sc != nullptr && sc->is_object()) {
        s.self_calibration = decode_self_calibration(*sc);  // 1.6
    }
    return s;
}

Poll decode_poll(const json& j) {
    Poll p;
    p.time = number(j, "time");
    p.samples = objects(j, "samples", decode_sample);
    p.positions = objects(j, "positions", decode_position);
    return p;
}

Strokes decode_strokes(const json& j) {
    Strokes s;
    s.count = integer<std::uint32_t>(j, "count");
    s.limit = integer<std::uint32_t>(j, "limit");
    return s;
}

Decoded decode_object(const json& j) {
    const json* cls = field(j, "class");
    if (cls == nullptr || !cls->is_string()) {
        return UnknownClass{};
    }
    const std::string& name = cls->get_ref<const std::string&>();
    if (name == "SAMPLE") {  // the most frequent first
        return Message{decode_sample(j)};
    }
    if (name == "POSITION") {
        return Message{decode_position(j)};
    }
    if (name == "STROKE_START") {
        return Message{decode_stroke_start(j)};
    }
    if (name == "STROKE") {
        return Message{decode_stroke(j)};
    }
    if (name == "GAP") {
        return Message{decode_gap(j)};
    }
    if (name == "DEVICE") {
        return Message{decode_device(j)};
    }
    if (name == "VERSION") {
        return Message{decode_version(j)};
    }
    if (name == "ERROR") {
        return Message{decode_error(j)};
    }
    if (name == "WATCH") {
        return Message{decode_watch(j)};
    }
    if (name == "DEVICES") {
        return Message{decode_devices(j)};
    }
    if (name == "STATUS") {
        return Message{decode_status(j)};
    }
    if (name == "POLL") {
        return Message{decode_poll(j)};
    }
    if (name == "STROKES") {
        return Message{decode_strokes(j)};
    }
    return UnknownClass{name};
}

}  // namespace

Decoded decode(std::string_view line) {
    try {
        const json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
        if (!j.is_object()) {  // also the "discarded" value of a parse error
            return NotAnObject{};
        }
        return decode_object(j);
    } catch (...) {
        // Only std::bad_alloc can get here: the parser runs without exceptions and every read is
        // type-checked. A line that cannot be held is as good as no message.
        return NotAnObject{};
    }
}

}  // namespace zstar::proto
