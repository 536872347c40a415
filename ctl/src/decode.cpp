// Field-by-field, type-checked reads: a wrong type is treated as an absent field.
#include "decode.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace zstar::ctl {

namespace {

using json = nlohmann::ordered_json;

double number(const json& j, const char* key, double fallback = 0.0) {
    const auto it = j.find(key);
    return it != j.end() && it->is_number() ? it->get<double>() : fallback;
}

template <typename Unsigned>
Unsigned unsigned_number(const json& j, const char* key) {
    const auto it = j.find(key);
    if (it == j.end() || !it->is_number_integer()) {
        return 0;
    }
    if (it->is_number_unsigned()) {
        const auto v = it->get<std::uint64_t>();
        return v > std::numeric_limits<Unsigned>::max() ? Unsigned{0} : static_cast<Unsigned>(v);
    }
    const auto v = it->get<std::int64_t>();
    return v < 0 ? Unsigned{0} : static_cast<Unsigned>(static_cast<std::uint64_t>(v));
}

bool boolean(const json& j, const char* key, bool fallback = false) {
    const auto it = j.find(key);
    if (it == j.end()) {
        return fallback;
    }
    if (it->is_boolean()) {
        return it->get<bool>();
    }
    if (it->is_number()) {  // gpsd sends a timestamp for "activated"; non-zero means yes
        return it->get<double>() != 0.0;
    }
    if (it->is_string()) {
        return !it->get_ref<const std::string&>().empty();
    }
    return fallback;
}

std::string text(const json& j, const char* key) {
    const auto it = j.find(key);
    return it != j.end() && it->is_string() ? it->get<std::string>() : std::string{};
}

std::array<double, 3> vec3(const json& j, const char* key) {
    std::array<double, 3> v{};
    const auto it = j.find(key);
    if (it == j.end() || !it->is_array()) {
        return v;
    }
    for (std::size_t i = 0; i < 3 && i < it->size(); ++i) {
        if ((*it)[i].is_number()) {
            v[i] = (*it)[i].get<double>();
        }
    }
    return v;
}

/// "15a2" (the daemon's spelling) or a plain number.
std::optional<std::uint16_t> usb_id(const json& j, const char* key) {
    const auto it = j.find(key);
    if (it == j.end()) {
        return std::nullopt;
    }
    if (it->is_number_unsigned()) {
        return static_cast<std::uint16_t>(it->get<std::uint64_t>() & 0xFFFFU);
    }
    if (it->is_string()) {
        try {
            return static_cast<std::uint16_t>(std::stoul(it->get<std::string>(), nullptr, 16) &
                                              0xFFFFU);
        } catch (const std::exception&) {
            return std::nullopt;
        }
    }
    return std::nullopt;
}

}  // namespace

std::optional<ServerLine> parse_server_line(std::string_view line) {
    json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (!j.is_object()) {
        return std::nullopt;
    }
    ServerLine out;
    out.cls = text(j, "class");
    out.json = std::move(j);
    return out;
}

proto::Version decode_version(const json& j) {
    proto::Version v;
    v.release = text(j, "release");
    v.proto_major = static_cast<int>(number(j, "proto_major", 0));
    v.proto_minor = static_cast<int>(number(j, "proto_minor", 0));
    return v;
}

proto::Sample decode_sample(const json& j) {
    proto::Sample s;
    s.sensor = unsigned_number<unsigned>(j, "sensor");
    s.t = number(j, "t");
    s.acc = vec3(j, "acc");
    s.buttons = unsigned_number<unsigned>(j, "buttons");
    s.interpolated = boolean(j, "interpolated");
    return s;
}

proto::StrokeStart decode_stroke_start(const json& j) {
    proto::StrokeStart s;
    s.sensor = unsigned_number<unsigned>(j, "sensor");
    s.stroke = unsigned_number<std::uint32_t>(j, "stroke");
    s.t = number(j, "t");
    return s;
}

proto::Position decode_position(const json& j) {
    proto::Position p;
    p.sensor = unsigned_number<unsigned>(j, "sensor");
    p.stroke = unsigned_number<std::uint32_t>(j, "stroke");
    p.t = number(j, "t");
    p.position = vec3(j, "position");
    p.provisional = boolean(j, "provisional", true);
    return p;
}

proto::Stroke decode_stroke(const json& j) {
    proto::Stroke s;
    s.sensor = unsigned_number<unsigned>(j, "sensor");
    s.stroke = unsigned_number<std::uint32_t>(j, "stroke");
    s.t_start = number(j, "t_start");
    s.t_end = number(j, "t_end");
    s.press = number(j, "press", s.t_start);
    s.release = number(j, "release", s.t_end);
    s.displacement = vec3(j, "displacement");
    s.distance = number(j, "distance", std::hypot(s.displacement[0], s.displacement[1]));
    s.confidence = number(j, "confidence", 1.0);
    if (const auto it = j.find("reasons"); it != j.end() && it->is_array()) {
        for (const json& r : *it) {
            if (r.is_string()) {
                s.reasons.push_back(r.get<std::string>());
            }
        }
    }
    if (const auto it = j.find("path"); it != j.end() && it->is_array()) {
        std::vector<proto::PathPoint> path;
        path.reserve(it->size());
        for (const json& row : *it) {
            if (!row.is_array() || row.size() < 4 || !row[0].is_number() || !row[1].is_number() ||
                !row[2].is_number() || !row[3].is_number()) {
                continue;
            }
            path.push_back({row[0].get<double>(),
                            {row[1].get<double>(), row[2].get<double>(), row[3].get<double>()}});
        }
        s.path = std::move(path);
    }
    if (const auto it = j.find("time"); it != j.end() && it->is_string()) {
        s.time = it->get<std::string>();
    }
    return s;
}

proto::Gap decode_gap(const json& j) {
    proto::Gap g;
    g.sensor = unsigned_number<unsigned>(j, "sensor");
    g.first_seq = unsigned_number<std::uint64_t>(j, "first_seq");
    g.samples = unsigned_number<std::uint64_t>(j, "samples");
    return g;
}

proto::Device decode_device(const json& j) {
    proto::Device d;
    d.path = text(j, "path");
    d.activated = boolean(j, "activated");
    d.state = text(j, "state");
    d.vendor_id = usb_id(j, "vendor_id");
    d.product_id = usb_id(j, "product_id");
    if (const auto it = j.find("serial"); it != j.end() && it->is_string()) {
        d.serial = it->get<std::string>();
    }
    if (const auto it = j.find("usb_port"); it != j.end() && it->is_string()) {
        d.usb_port = it->get<std::string>();
    }
    if (const auto it = j.find("sensors"); it != j.end() && it->is_array()) {
        for (const json& s : *it) {
            if (s.is_number_unsigned()) {
                d.sensors.push_back(static_cast<unsigned>(s.get<std::uint64_t>()));
            }
        }
    }
    d.mode16 = boolean(j, "mode16");
    return d;
}

proto::Error decode_error(const json& j) {
    return proto::Error{text(j, "message")};
}

}  // namespace zstar::ctl
