// Formatting with std::to_chars: no locale, no iostream state.
#include "format.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "zstar/core/types.hpp"
#include "zstar/proto/codec.hpp"

namespace zstar::ctl {

namespace {

using json = nlohmann::ordered_json;

constexpr double kCmPerM = 100.0;

std::string pad_right(std::string s, std::size_t width) {
    if (s.size() < width) {
        s.append(width - s.size(), ' ');
    }
    return s;
}

std::string pad_left(std::string s, std::size_t width) {
    if (s.size() < width) {
        s.insert(0, width - s.size(), ' ');
    }
    return s;
}

std::string label_of(std::string key) {
    std::replace(key.begin(), key.end(), '_', ' ');
    return key;
}

std::string scalar_text(const json& v) {
    if (v.is_string()) {
        return v.get<std::string>();
    }
    if (v.is_boolean()) {
        return v.get<bool>() ? "yes" : "no";
    }
    if (v.is_number_float()) {
        return fixed(v.get<double>(), 3);
    }
    return v.dump();
}

std::string hex4(std::uint16_t v) {
    std::array<char, 8> buf{};
    const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v, 16);
    std::string s(buf.data(), end);
    return std::string(4 - std::min<std::size_t>(4, s.size()), '0') + s;
}

}  // namespace

std::string fixed(double value, int decimals) {
    if (!std::isfinite(value)) {
        return std::isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf");
    }
    std::array<char, 64> buf{};
    const auto [end, ec] = std::to_chars(
        buf.data(), buf.data() + buf.size(), value, std::chars_format::fixed, decimals);
    if (ec != std::errc{}) {
        return "?";
    }
    std::string s(buf.data(), end);
    // A value that rounds to zero prints without its sign ("-0.00" -> "0.00").
    if (s.front() == '-' && s.find_first_not_of("-0.") == std::string::npos) {
        s.erase(0, 1);
    }
    return s;
}

std::string signed_fixed(double value, int decimals) {
    std::string s = fixed(value, decimals);
    if (s.front() != '-' && s != "nan") {
        s.insert(0, 1, '+');
    }
    return s;
}

std::string format_stroke(const proto::Stroke& stroke) {
    std::string s;
    if (stroke.sensor != 0) {
        s += "sensor " + std::to_string(stroke.sensor) + " ";
    }
    s += "stroke " + std::to_string(stroke.stroke) + ": " + fixed(stroke.distance * kCmPerM, 2) +
         " cm";
    if (stroke.uncertainty) {
        s += " +- " + fixed(*stroke.uncertainty * kCmPerM, 2);  // 1.5: the 1-sigma error, cm
    }
    s += "  (dx " + signed_fixed(stroke.displacement[0] * kCmPerM, 2) + " dy " +
         signed_fixed(stroke.displacement[1] * kCmPerM, 2) + " cm)  " +
         fixed(stroke.release - stroke.press, 2) + " s  confidence " + fixed(stroke.confidence, 2);
    if (!stroke.reasons.empty()) {
        s += " (";
        for (std::size_t i = 0; i < stroke.reasons.size(); ++i) {
            s += (i > 0 ? ", " : "") + stroke.reasons[i];
        }
        s += ")";
    }
    return s;
}

std::string format_cursor(const proto::Position& position) {
    std::string s;
    if (position.sensor != 0) {
        s += "sensor " + std::to_string(position.sensor) + " ";
    }
    s += "stroke " + std::to_string(position.stroke) + "  \u25CF  x " +
         signed_fixed(position.position[0] * kCmPerM, 2) + " cm  y " +
         signed_fixed(position.position[1] * kCmPerM, 2) + " cm";
    return s;
}

std::string format_device_event(const proto::Device& device) {
    std::string s = "receiver " + (device.path.empty() ? std::string("(unknown)") : device.path) +
                    (device.activated ? " connected" : " lost");
    if (!device.state.empty() && device.state != "streaming") {
        s += " (" + device.state + ")";
    }
    if (device.activated && !device.sensors.empty()) {
        s += ", sensors";
        for (std::size_t i = 0; i < device.sensors.size(); ++i) {
            s += (i > 0 ? "," : " ") + std::to_string(device.sensors[i]);
        }
    }
    return s;
}

std::string format_sample(const proto::Sample& sample) {
    constexpr double kG = core::kGravityMps2;
    return "s" + std::to_string(sample.sensor) + "  " + fixed(sample.t, 3) + " s  acc  " +
           signed_fixed(sample.acc[0] / kG, 3) + "  " + signed_fixed(sample.acc[1] / kG, 3) + "  " +
           signed_fixed(sample.acc[2] / kG, 3) + " g  buttons " + std::to_string(sample.buttons) +
           (sample.interpolated ? "  (interpolated)" : "");
}

std::string format_gap(const proto::Gap& gap) {
    return "sensor " + std::to_string(gap.sensor) + ": " + std::to_string(gap.samples) +
           " samples lost by the radio (from seq " + std::to_string(gap.first_seq) +
           "), interpolated";
}

std::string format_status(std::string_view status_line) {
    const json status = json::parse(status_line, nullptr, /*allow_exceptions=*/false);
    if (!status.is_object()) {
        return "zstard status\n";  // not an object: no fields to show
    }
    std::size_t width = 0;
    for (const auto& [key, value] : status.items()) {
        if (key != "class" && !value.is_structured()) {
            width = std::max(width, key.size());
        }
    }
    std::string out = "zstard status\n";
    for (const auto& [key, value] : status.items()) {
        if (key == "class" || value.is_structured()) {
            continue;
        }
        out += "  " + pad_right(label_of(key), width + 2) + pad_left(scalar_text(value), 12) + "\n";
    }
    for (const auto& [key, value] : status.items()) {
        if (!value.is_structured() || (key == "self_calibration" && value.is_object())) {
            continue;  // self_calibration: its own lines below
        }
        out += label_of(key) + "\n";
        if (!value.is_array()) {
            out += "  " + value.dump() + "\n";
            continue;
        }
        if (value.empty()) {
            out += "  (none)\n";
            continue;
        }
        // Columns: every key of every row, in first-seen order.
        std::vector<std::string> columns;
        for (const json& row : value) {
            if (!row.is_object()) {
                continue;
            }
            for (const auto& [ckey, cvalue] : row.items()) {
                if (std::find(columns.begin(), columns.end(), ckey) == columns.end()) {
                    columns.push_back(ckey);
                }
            }
        }
        std::vector<std::size_t> widths;
        for (const std::string& c : columns) {
            std::size_t w = c.size();
            for (const json& row : value) {
                if (row.is_object() && row.contains(c)) {
                    w = std::max(w, scalar_text(row.at(c)).size());
                }
            }
            widths.push_back(w);
        }
        out += " ";
        for (std::size_t c = 0; c < columns.size(); ++c) {
            out += " " + pad_left(columns[c], widths[c]);
        }
        out += "\n";
        for (const json& row : value) {
            out += " ";
            if (!row.is_object()) {
                out += " " + row.dump() + "\n";
                continue;
            }
            for (std::size_t c = 0; c < columns.size(); ++c) {
                out += " " + pad_left(row.contains(columns[c]) ? scalar_text(row.at(columns[c]))
                                                               : std::string("-"),
                                      widths[c]);
            }
            out += "\n";
        }
    }
    if (const auto sc = status.find("self_calibration"); sc != status.end() && sc->is_object()) {
        const proto::Decoded d = proto::decode(status_line);
        const auto* m = std::get_if<proto::Message>(&d);
        const auto* st = m != nullptr ? std::get_if<proto::Status>(m) : nullptr;
        if (st != nullptr && st->self_calibration) {
            out += format_self_calibration(*st->self_calibration);
        }
    }
    return out;
}

std::string format_self_calibration(const proto::SelfCalibration& sc) {
    constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;
    const auto mg = [](double mps2) {
        return 1000.0 * mps2 / core::kGravityMps2;
    };
    const auto triple = [](const std::array<double, 3>& v, double factor, int decimals) {
        return signed_fixed(factor * v[0], decimals) + "/" + signed_fixed(factor * v[1], decimals) +
               "/" + signed_fixed(factor * v[2], decimals);
    };
    std::string out = "self-calibration: " + (sc.mode.empty() ? std::string("?") : sc.mode) +
                      (sc.file.empty() ? ", not kept across restarts" : ", kept in " + sc.file) +
                      "\n";
    if (!sc.file_error.empty()) {
        out += "  file problem: " + sc.file_error + "\n";
    }
    if (sc.sensors.empty()) {
        out += "  (no sensor seen yet)\n";
    }
    for (const proto::SensorSelfCalibration& s : sc.sensors) {
        out += "  sensor " + std::to_string(s.sensor) + ": ";
        const std::string spread = fixed(s.spread * kDegPerRad, 0);
        if (s.state == "collecting") {
            out += "collecting (" +
                   (s.rests < s.rests_needed ? std::to_string(s.rests) + " of " +
                                                   std::to_string(s.rests_needed) + " rests"
                                             : std::to_string(s.rests) + " rests") +
                   ", spread " + spread + " of " + fixed(s.spread_needed * kDegPerRad, 0) + " deg" +
                   (s.applied ? "; the last fit stays applied" : "") + ")\n";
            continue;
        }
        const std::string verdict = s.state == "ready"
                                        ? (s.applied ? "applied" : "ready, not applied")
                                        : (s.applied ? "refused, the last fit stays applied"
                                                     : "refused (no held-out gain)");
        out += verdict + " (" + std::to_string(s.rests) + " rests, spread " + spread +
               " deg, bias " + triple(s.bias, 1000.0 / core::kGravityMps2, 0) + " mg, scale " +
               triple(s.scale, 100.0, 1) + " %, cross " + fixed(100.0 * s.cross, 1) +
               " %; |a| error " + fixed(mg(s.residual_before), 1) + " -> " +
               fixed(mg(s.residual_after), 1) + " mg, held out " +
               fixed(mg(s.residual_heldout), 1) + " mg, confidence " + fixed(s.confidence, 2) +
               ")\n";
    }
    return out;
}

std::string format_devices(const proto::Devices& devices) {
    if (devices.devices.empty()) {
        return "no receiver known to zstard (it waits for one to be plugged in)\n";
    }
    std::string out;
    for (const proto::Device& d : devices.devices) {
        out += (d.path.empty() ? std::string("(no path)") : d.path) + "  " +
               (d.activated ? "active" : "inactive") +
               (d.state.empty() ? std::string() : "  state " + d.state) + "\n";
        std::string usb;
        if (d.vendor_id && d.product_id) {
            usb += "  usb " + hex4(*d.vendor_id) + ":" + hex4(*d.product_id);
        }
        if (d.serial) {
            usb += "  serial " + *d.serial;
        }
        if (d.usb_port) {
            usb += "  port " + *d.usb_port;
        }
        if (!usb.empty()) {
            out += " " + usb + "\n";
        }
        out += "   sensors";
        if (d.sensors.empty()) {
            out += " none";
        }
        for (std::size_t i = 0; i < d.sensors.size(); ++i) {
            out += (i > 0 ? ", " : " ") + std::to_string(d.sensors[i]);
        }
        out += std::string("  mode16 ") + (d.mode16 ? "yes" : "no") + "\n";
    }
    return out;
}

bool CursorThrottle::due(unsigned sensor, std::uint32_t stroke, double t) noexcept {
    if (!any_ || sensor != sensor_ || stroke != stroke_ || t - last_t_ >= period_s_ ||
        t < last_t_) {
        any_ = true;
        sensor_ = sensor;
        stroke_ = stroke;
        last_t_ = t;
        return true;
    }
    return false;
}

}  // namespace zstar::ctl
