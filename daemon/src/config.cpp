// Configuration file parsing and the pipeline's keys.
#include "config.hpp"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <sstream>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "zstar/sensors.hpp"
#include "zstar/text_file.hpp"

#include "service.hpp"

namespace zstar::daemon {
namespace {

std::string trim(const std::string& s) {
    const auto b = s.find_first_not_of(" \t\r");
    if (b == std::string::npos) {
        return "";
    }
    const auto e = s.find_last_not_of(" \t\r");
    return s.substr(b, e - b + 1);
}

[[noreturn]] void fail(const ConfigFile& f,
                       const ConfigFile::Entry* e,
                       const std::string& key,
                       const std::string& why) {
    std::string where = f.path.empty() ? std::string("config") : f.path;
    if (e != nullptr) {
        where += ":" + std::to_string(e->line);
    }
    throw ConfigError(where + ": " + key + ": " + why);
}

/// A calibration file named by a key: read here (the daemon opens files), parsed by core.
core::SensorCalibration load_calibration_file(const std::string& path) {
    constexpr std::uintmax_t kMaxBytes = 64 * 1024;  // a few lines; bounded like any file read
    return core::parse_calibration_text(read_text_file(path, kMaxBytes, "calibration file"), path);
}

/// A figure for a message: "60", "0.25", not std::to_string's "60.000000".
std::string format_number(double v) {
    char text[32];
    std::snprintf(text, sizeof text, "%g", v);
    return text;
}

/// A rule across keys: each key is named with the line that sets it ("default" when the file
/// leaves it out), and the message is anchored at the last of those lines, the one most likely
/// just edited; so the user sees every line to look at, not only the one that tipped it over.
[[noreturn]] void fail_across(const ConfigFile& f,
                              std::initializer_list<std::string_view> keys,
                              const std::string& why) {
    std::string where = f.path.empty() ? std::string("config") : f.path;
    std::string names;
    int anchor = 0;
    for (const auto key : keys) {
        const auto it = f.entries.find(std::string(key));
        names += names.empty() ? "" : ", ";
        names += std::string(key) + " = ";
        if (it == f.entries.end()) {
            names += "default";
        } else {
            names += it->second.value + " (line " + std::to_string(it->second.line) + ")";
            anchor = std::max(anchor, it->second.line);
        }
    }
    if (anchor > 0) {
        where += ":" + std::to_string(anchor);
    }
    throw ConfigError(where + ": " + names + ": " + why);
}

double to_double(const ConfigFile& f, const std::string& key, const ConfigFile::Entry& e) {
    const char* begin = e.value.c_str();
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(begin, &end);
    if (end == begin || *end != '\0' || errno != 0 || !std::isfinite(v)) {
        fail(f, &e, key, "'" + e.value + "' is not a number");
    }
    return v;
}

long to_long(const ConfigFile& f, const std::string& key, const ConfigFile::Entry& e) {
    long v = 0;
    const auto* first = e.value.data();
    const auto* last = first + e.value.size();
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (ec != std::errc() || ptr != last) {
        fail(f, &e, key, "'" + e.value + "' is not an integer");
    }
    return v;
}

bool to_bool(const ConfigFile& f, const std::string& key, const ConfigFile::Entry& e) {
    if (e.value == "true" || e.value == "yes" || e.value == "on" || e.value == "1") {
        return true;
    }
    if (e.value == "false" || e.value == "no" || e.value == "off" || e.value == "0") {
        return false;
    }
    fail(f, &e, key, "'" + e.value + "' is not a boolean (true/false)");
}

using Setter = std::function<void(const std::string&, const ConfigFile::Entry&)>;

/// Setters for one kind of value each; the range check names the key and the limits.
Setter real_setter(const ConfigFile& file, double& field, double min, double max) {
    return [&file, &field, min, max](const std::string& key, const ConfigFile::Entry& e) {
        const double v = to_double(file, key, e);
        if (v < min || v > max) {
            fail(file,
                 &e,
                 key,
                 "must be between " + std::to_string(min) + " and " + std::to_string(max));
        }
        field = v;
    };
}

/// An integer key within [min, max]; the message names the key, the limits and their unit.
long to_long_in(const ConfigFile& f,
                const std::string& key,
                const ConfigFile::Entry& e,
                long min,
                long max,
                const std::string& unit = "") {
    const long v = to_long(f, key, e);
    if (v < min || v > max) {
        fail(f,
             &e,
             key,
             "must be between " + std::to_string(min) + " and " + std::to_string(max) + unit);
    }
    return v;
}

template <typename Int>
Setter integer_setter(const ConfigFile& file, Int& field, long min, long max) {
    return [&file, &field, min, max](const std::string& key, const ConfigFile::Entry& e) {
        field = static_cast<Int>(to_long_in(file, key, e, min, max));
    };
}

Setter millis_setter(const ConfigFile& file, std::chrono::milliseconds& field, long min, long max) {
    return [&file, &field, min, max](const std::string& key, const ConfigFile::Entry& e) {
        field = std::chrono::milliseconds(to_long_in(file, key, e, min, max, " ms"));
    };
}

/// A key naming one of `choices`; otherwise "'x' is not a or b" / "is not one of a, b, c".
template <typename Enum>
Setter choice_setter(const ConfigFile& file,
                     Enum& field,
                     std::vector<std::pair<std::string, Enum>> choices) {
    return [&file, &field, choices = std::move(choices)](const std::string& key,
                                                         const ConfigFile::Entry& e) {
        for (const auto& [name, value] : choices) {
            if (e.value == name) {
                field = value;
                return;
            }
        }
        std::string names = choices.size() == 2 ? "" : "one of ";
        for (std::size_t i = 0; i < choices.size(); ++i) {
            if (i > 0) {
                names += choices.size() == 2 ? " or " : ", ";
            }
            names += choices[i].first;
        }
        fail(file, &e, key, "'" + e.value + "' is not " + names);
    };
}

Setter integrator_setter(const ConfigFile& file, core::IntegratorKind& field) {
    return choice_setter(file,
                         field,
                         {{"running_sum", core::IntegratorKind::RunningSum},
                          {"trapezoid", core::IntegratorKind::Trapezoid},
                          {"simpson13", core::IntegratorKind::Simpson13},
                          {"simpson38", core::IntegratorKind::Simpson38}});
}

Setter bool_setter(const ConfigFile& file, bool& field) {
    return [&file, &field](const std::string& key, const ConfigFile::Entry& e) {
        field = to_bool(file, key, e);
    };
}

Setter text_setter(std::string& field) {
    return [&field](const std::string&, const ConfigFile::Entry& e) {
        field = e.value;
    };
}

/// Runs the setter of every key in `sections`; a key there without a setter is an error.
void apply_sections(
    const ConfigFile& file,
    std::initializer_list<std::string_view> sections,
    const std::map<std::string, Setter>& setters,
    const std::function<bool(const std::string&, const ConfigFile::Entry&)>& special = {}) {
    for (const auto& [key, entry] : file.entries) {
        const auto dot = key.find('.');
        const std::string_view section =
            dot == std::string::npos ? std::string_view{} : std::string_view(key).substr(0, dot);
        if (std::find(sections.begin(), sections.end(), section) == sections.end()) {
            continue;  // another part of the daemon's
        }
        if (special && special(key, entry)) {
            continue;
        }
        const auto it = setters.find(key);
        if (it == setters.end()) {
            fail(file, &entry, key, "unknown key");
        }
        it->second(key, entry);
    }
}

/// Every section a configuration file may have (CONFIG.md); another name is a mistake.
constexpr std::string_view kSections[] = {
    "daemon", "receiver", "igtl", "pipeline", "default", "thesis", "calibration"};

}  // namespace

ConfigFile ConfigFile::parse(const std::string& text, const std::string& path) {
    ConfigFile file;
    file.path = path;
    std::istringstream in(text);
    std::string line;
    std::string section;
    int number = 0;
    while (std::getline(in, line)) {
        ++number;
        const auto hash = line.find('#');
        if (hash != std::string::npos) {
            line.erase(hash);
        }
        line = trim(line);
        if (line.empty()) {
            continue;
        }
        if (line.front() == '[') {
            if (line.back() != ']' || line.size() < 3) {
                throw ConfigError(path + ":" + std::to_string(number) +
                                  ": malformed section header");
            }
            section = trim(line.substr(1, line.size() - 2));
            if (std::find(std::begin(kSections), std::end(kSections), section) ==
                std::end(kSections)) {
                throw ConfigError(path + ":" + std::to_string(number) + ": unknown section [" +
                                  section +
                                  "] (known: daemon, receiver, igtl, pipeline, default, thesis, "
                                  "calibration)");
            }
            continue;
        }
        const auto eq = line.find('=');
        if (eq == std::string::npos) {
            throw ConfigError(path + ":" + std::to_string(number) + ": expected key = value");
        }
        const std::string key = trim(line.substr(0, eq));
        const std::string value = trim(line.substr(eq + 1));
        if (key.empty()) {
            throw ConfigError(path + ":" + std::to_string(number) + ": empty key");
        }
        if (section.empty()) {
            throw ConfigError(path + ":" + std::to_string(number) + ": '" + key +
                              "' comes before any [section] header");
        }
        const std::string full = section + "." + key;
        if (file.entries.count(full) != 0) {
            throw ConfigError(path + ":" + std::to_string(number) + ": " + full + " is set twice");
        }
        file.entries[full] = Entry{value, number};
    }
    return file;
}

ConfigFile ConfigFile::load(const std::string& path) {
    // A configuration is a few KiB: at most 1 MiB, and only a regular file (a device node or
    // FIFO named by mistake gives an error, not a read that never ends).
    constexpr std::uintmax_t kMaxBytes = 1024 * 1024;
    try {
        return parse(read_text_file(path, kMaxBytes, "configuration file"), path);
    } catch (const ConfigError&) {
        throw;
    } catch (const std::runtime_error& e) {
        throw ConfigError(e.what());
    }
}

namespace {

/// The rules between [pipeline]/[default] keys, checked here so that the message names the
/// lines; core::Pipeline checks them again for callers that build a configuration in code.
void check_pipeline_across_keys(const ConfigFile& file, const core::PipelineConfig& c) {
    const double nyquist_hz = 0.5 * c.sample_rate_hz;
    if (!(c.fir.cutoff_hz < nyquist_hz)) {
        fail_across(file,
                    {"pipeline.fir_cutoff_hz", "pipeline.sample_rate_hz"},
                    "the filter cut-off must lie below half the sample rate (" +
                        format_number(nyquist_hz) + " Hz)");
    }
    const double window_s = c.pre_rest_max_s + c.max_stroke_s + c.post_rest_s;
    const double need = std::round(window_s * c.sample_rate_hz) + 16;  // as core rounds
    if (static_cast<double>(c.history_samples) < need) {
        fail_across(file,
                    {"pipeline.history_samples",
                     "pipeline.pre_rest_max_s",
                     "pipeline.max_stroke_s",
                     "pipeline.post_rest_s",
                     "pipeline.sample_rate_hz"},
                    "the history must hold the longest stroke window and its rests: at least " +
                        format_number(need) + " samples");
    }
    if (c.self_calibration.min_rests > c.self_calibration.capacity) {
        fail_across(file,
                    {"calibration.self_min_rests", "calibration.self_rests_kept"},
                    "the rests a fit needs must not exceed the rests kept");
    }
    const auto& d = c.default_method;
    if (d.ref_slice_far_s < d.ref_slice_near_s) {
        fail_across(file,
                    {"default.ref_slice_far_s", "default.ref_slice_near_s"},
                    "the far end of the reference slice must not come before its near end");
    }
}

}  // namespace

void apply_pipeline_config(const ConfigFile& file, core::PipelineConfig& c) {
    auto number = [&file](double& field, double min, double max) {
        return real_setter(file, field, min, max);
    };
    auto count = [&file](unsigned& field, long min, long max) {
        return integer_setter(file, field, min, max);
    };
    auto flag = [&file](bool& field) {
        return bool_setter(file, field);
    };
    auto& d = c.default_method;
    auto& sc = c.self_calibration;
    const std::map<std::string, Setter> setters = {
        {"pipeline.method",
         choice_setter(file,
                       c.method,
                       {{"default", core::Method::Default}, {"thesis", core::Method::Thesis}})},
        {"pipeline.sample_rate_hz", number(c.sample_rate_hz, 1, 10000)},
        {"pipeline.counts_per_g", number(c.counts_per_g, 1, 1e6)},
        {"pipeline.button",
         [&](const std::string& key, const ConfigFile::Entry& e) {
             const long b = to_long(file, key, e);
             if (b < 1 || b > 3) {
                 fail(file, &e, key, "must be 1, 2 or 3");
             }
             c.button_mask = static_cast<std::uint8_t>(1U << (b - 1));
         }},
        {"pipeline.debounce_samples", count(c.debounce_samples, 0, 120)},
        {"pipeline.pre_rest_max_s", number(c.pre_rest_max_s, 0, 10)},
        {"pipeline.post_rest_s", number(c.post_rest_s, 0, 10)},
        {"pipeline.max_stroke_s", number(c.max_stroke_s, 0.1, 60)},
        {"pipeline.thesis_max_post_rest_s", number(c.thesis_max_post_rest_s, 0.1, 60)},
        {"pipeline.history_samples",
         [&](const std::string& key, const ConfigFile::Entry& e) {
             // Memory per sensor: the ring, 64 bytes a sample, fills over time; the stroke record
             // and solver scratch (160 more) are touched only as far as the longest stroke
             // window. At 65536 and 120 Hz, 16 sensors hold about 90 MiB at most, under the
             // unit's MemoryMax=128M.
             c.history_samples = static_cast<std::size_t>(to_long_in(file, key, e, 256, 1 << 16));
         }},
        {"pipeline.path", flag(c.emit_path)},
        {"pipeline.calibration",
         [&](const std::string& key, const ConfigFile::Entry& e) {
             try {
                 c.calibration = load_calibration_file(e.value);
             } catch (const std::exception& ex) {
                 fail(file, &e, key, ex.what());
             }
         }},
        {"pipeline.fir_cutoff_hz", number(c.fir.cutoff_hz, 0.1, 1000)},
        {"thesis.integrator", integrator_setter(file, c.thesis.integrator)},
        {"thesis.min_rest_samples", integer_setter(file, c.thesis.min_rest_samples, 1, 1200)},
        {"default.integrator", integrator_setter(file, d.integrator)},
        {"default.ref_slice_near_s", number(d.ref_slice_near_s, 0, 5)},
        {"default.ref_slice_far_s", number(d.ref_slice_far_s, 0, 5)},
        {"default.threshold_lsb", number(d.threshold_lsb, 0, 100)},
        {"default.threshold_sigma", number(d.threshold_sigma, 0, 100)},
        {"default.margin_s", number(d.margin_s, 0, 2)},
        {"default.rest_window_s", number(d.rest_window_s, 0.01, 5)},
        {"default.min_rest_s", number(d.min_rest_s, 0, 5)},
        {"default.rest_weight_power", number(d.rest_weight_power, 0, 4)},
        {"default.progress_interpolation", flag(d.progress_interpolation)},
        {"default.ref_quiet_lsb", number(d.ref_quiet_lsb, 0, 100)},
        {"default.ref_search_s", number(d.ref_search_s, 0, 10)},
        {"default.trace_fraction", number(d.trace_fraction, 0, 1)},
        {"default.pass_contraction", number(d.pass_contraction, 0, 1)},
        {"default.progress_min_chord_m", number(d.progress_min_chord_m, 0, 1)},
        {"default.timing_max_shift", number(d.timing_max_shift, 0, 1)},
        {"default.timing_min_tilt_deg", number(d.timing_min_tilt_deg, 0, 90)},
        {"default.timing_steps", count(d.timing_steps, 0, 10)},
        {"default.timing_max_across", number(d.timing_max_across, 0, 1000)},
        {"default.low_signal_lsb", number(d.low_signal_lsb, 0, 100)},
        {"default.consecutive", count(d.consecutive, 1, 120)},
        {"default.passes", count(d.passes, 1, 10)},
        {"default.scale_trim", flag(d.scale_trim)},
        {"calibration.self_calibration",
         choice_setter(file,
                       sc.mode,
                       [] {
                           // the names STATUS reports (core::to_string), so the two cannot drift
                           // apart
                           std::vector<std::pair<std::string, core::SelfCalibrationMode>> modes;
                           for (const auto mode : {core::SelfCalibrationMode::Off,
                                                   core::SelfCalibrationMode::Report,
                                                   core::SelfCalibrationMode::Apply}) {
                               modes.emplace_back(core::to_string(mode), mode);
                           }
                           return modes;
                       }())},
        {"calibration.self_calibration_file",
         [](const std::string&, const ConfigFile::Entry&) {
         }},  // zstard's: apply_daemon_config
        {"calibration.self_min_rests", integer_setter(file, sc.min_rests, 3, 128)},
        {"calibration.self_rests_kept", integer_setter(file, sc.capacity, 3, 128)},
        {"calibration.self_min_spread_deg", number(sc.min_spread_deg, 0, 180)},
        {"calibration.self_min_gain", number(sc.min_gain, 0, 0.95)},
    };
    // calibration.sensorN: one key per sensor, handled before the fixed keys.
    auto per_sensor = [&](const std::string& key, const ConfigFile::Entry& entry) {
        if (key.rfind("pipeline.calibration.sensor", 0) != 0) {
            return false;
        }
        const ConfigFile::Entry index_entry{
            key.substr(std::string("pipeline.calibration.sensor").size()), entry.line};
        const long i = to_long(file, key, index_entry);
        if (i < 0 || i > kMaxSensorIndex) {
            fail(file, &entry, key, "sensor index must be 0..15");
        }
        try {
            c.per_sensor_calibration[static_cast<std::size_t>(i)] =
                load_calibration_file(entry.value);
        } catch (const std::exception& ex) {
            fail(file, &entry, key, ex.what());
        }
        c.has_sensor_calibration[static_cast<std::size_t>(i)] = true;
        return true;
    };
    apply_sections(file, {"pipeline", "default", "thesis", "calibration"}, setters, per_sensor);
    check_pipeline_across_keys(file, c);
    // Let the pipeline validate what is left (throws std::invalid_argument).
    try {
        static_cast<void>(core::Pipeline(c));
    } catch (const std::invalid_argument& ex) {
        throw ConfigError(file.path + ": " + ex.what());
    }
}

void apply_daemon_config(const ConfigFile& file, ServiceOptions& o, std::string& log_level) {
    auto text = [](std::string& field) {
        return text_setter(field);
    };
    auto integer = [&file](auto& field, long min, long max) {
        return integer_setter(file, field, min, max);
    };
    auto millis = [&file](std::chrono::milliseconds& field, long min, long max) {
        return millis_setter(file, field, min, max);
    };
    auto flag = [&file](bool& field) {
        return bool_setter(file, field);
    };
    auto& r = o.receiver;
    auto& p = r.protocol;
    long idle_s = o.clients.idle_timeout.count();
    const std::map<std::string, Setter> setters = {
        {"daemon.device", text(o.device)},
        {"daemon.socket", text(o.clients.socket_path)},
        {"daemon.record", text(r.record_path)},
        {"daemon.log_level", text(log_level)},
        {"daemon.max_clients", integer(o.clients.max_clients, 1, 65536)},
        {"daemon.client_queue_bytes", integer(o.clients.max_queue_bytes, 4096, 64L << 20)},
        {"daemon.client_soft_queue_bytes", integer(o.clients.soft_queue_bytes, 1024, 64L << 20)},
        {"daemon.client_queue_messages", integer(o.clients.max_queue_messages, 16, 1L << 20)},
        {"daemon.client_reply_bytes", integer(o.clients.max_reply_bytes, 1024, 64L << 20)},
        {"daemon.client_replies", integer(o.clients.max_replies, 1, 65536)},
        {"daemon.stroke_history", integer(o.stroke_history, 0, 1024)},
        {"daemon.max_requests_per_s", real_setter(file, o.clients.max_requests_per_s, 0.1, 1e5)},
        {"daemon.request_burst", real_setter(file, o.clients.request_burst, 1, 1e5)},
        {"daemon.max_bad_requests", integer(o.clients.max_bad_requests, 1, 1000)},
        {"daemon.idle_timeout_s", integer(idle_s, 0, 86400)},
        {"daemon.usb_serial", text(o.usb_serial)},
        {"daemon.usb_product_ids",
         [&](const std::string& key, const ConfigFile::Entry& e) {
             o.usb_product_ids.clear();
             std::stringstream list(e.value);
             std::string item;
             while (std::getline(list, item, ',')) {
                 item = trim(item);
                 char* end = nullptr;
                 const unsigned long v = std::strtoul(item.c_str(), &end, 0);
                 if (item.empty() || *end != '\0' || v > 0xFFFF) {
                     fail(file, &e, key, "'" + item + "' is not a USB product ID (e.g. 0x0120)");
                 }
                 o.usb_product_ids.push_back(static_cast<std::uint16_t>(v));
             }
         }},
        {"receiver.mode16", flag(p.mode16)},
        {"receiver.r_replies", text(p.r_replies)},
        {"receiver.index_encoding",
         choice_setter(
             file,
             p.index_encoding,
             {{"raw", driver::IndexEncoding::Raw}, {"ascii", driver::IndexEncoding::Ascii}})},
        {"receiver.mask_msb_first", flag(p.mask_msb_first)},
        {"receiver.sample_msb_first", flag(p.sample_msb_first)},
        {"receiver.strict_manage_byte", flag(p.strict_manage_byte)},
        {"receiver.sensor_mask", integer(p.sensor_mask, 1, 0xFFFF)},
        {"receiver.button_bits",
         [&](const std::string& key, const ConfigFile::Entry& e) {
             std::stringstream list(e.value);
             std::array<std::uint8_t, 3> bits{};
             for (auto& b : bits) {
                 long v = -1;
                 if (!(list >> v) || v < 0 || v > 7) {
                     fail(file, &e, key, "needs three bit numbers 0-7 (buttons 1, 2, 3)");
                 }
                 b = static_cast<std::uint8_t>(v);
             }
             p.button_bits = bits;
         }},
        {"receiver.default_counts_per_g", real_setter(file, p.default_counts_per_g, 1, 1e6)},
        {"receiver.read_identification", flag(p.read_identification)},
        {"receiver.polling_fallback", flag(p.polling_fallback)},
        {"receiver.reply_timeout_ms", millis(p.reply_timeout, 10, 10000)},
        {"receiver.attempts", integer(p.attempts, 1, 100)},
        {"receiver.keepalive_ms", millis(p.keepalive_interval, 100, 600000)},
        {"receiver.stale_after_ms", millis(p.stale_after, 10, 60000)},
        {"receiver.backoff_initial_ms", millis(r.backoff_initial, 10, 60000)},
        {"receiver.backoff_max_ms", millis(r.backoff_max, 10, 600000)},
        {"igtl.port", integer(o.igtl.port, 0, 65535)},
        {"igtl.bind", text(o.igtl.bind_address)},
        {"igtl.device_name", text(o.igtl_output.tool_name)},
        {"igtl.stroke_name", text(o.igtl_output.stroke_name)},
        {"igtl.rate", real_setter(file, o.igtl_output.rate_hz, 0, 1000)},
        {"igtl.max_clients", integer(o.igtl.max_clients, 1, 4096)},
        {"igtl.max_requests_per_s", real_setter(file, o.igtl.max_requests_per_s, 1, 100000)},
        {"igtl.queue_bytes", integer(o.igtl.max_queue_bytes, 4096, 64L << 20)},
    };
    apply_sections(file, {"daemon", "receiver", "igtl"}, setters);
    // Device names are checked here so that a bad pattern names the file, not a crash later.
    for (const auto* key : {"igtl.device_name", "igtl.stroke_name"}) {
        const auto it = file.entries.find(key);
        if (it == file.entries.end()) {
            continue;
        }
        try {
            static_cast<void>(igtl::expand_device_name(it->second.value, 15));
        } catch (const std::invalid_argument& e) {
            fail(file, &it->second, key, e.what());
        }
    }
    o.clients.idle_timeout = std::chrono::seconds(idle_s);
    // The self-calibration file: the key, else next to the calibration file; never one of the
    // calibration files themselves (zstard writes it, and must never write those).
    if (const auto it = file.entries.find("calibration.self_calibration_file");
        it != file.entries.end()) {
        o.self_calibration_file_set = true;
        o.self_calibration_file = it->second.value == "none" ? std::string() : it->second.value;
        if (it->second.value.empty()) {
            fail(file, &it->second, it->first, "needs a path (or none)");
        }
    } else if (const auto cal = file.entries.find("pipeline.calibration");
               cal != file.entries.end()) {
        o.self_calibration_file = cal->second.value + ".self";
    }
    if (!o.self_calibration_file.empty()) {
        std::error_code ec;
        const auto self = std::filesystem::weakly_canonical(o.self_calibration_file, ec);
        for (const auto& [key, entry] : file.entries) {
            if (key != "pipeline.calibration" && key.rfind("pipeline.calibration.sensor", 0) != 0) {
                continue;
            }
            std::error_code ec2;
            if (std::filesystem::weakly_canonical(entry.value, ec2) == self && !ec && !ec2) {
                const auto it = file.entries.find("calibration.self_calibration_file");
                fail(file,
                     it != file.entries.end() ? &it->second : &entry,
                     "calibration.self_calibration_file",
                     "is the calibration file of " + key +
                         ": zstard never writes a calibration file");
            }
        }
    }
    if (o.clients.soft_queue_bytes > o.clients.max_queue_bytes) {
        fail_across(file,
                    {"daemon.client_soft_queue_bytes", "daemon.client_queue_bytes"},
                    "samples are dropped from the soft bound on, which must not exceed the hard "
                    "bound that disconnects");
    }
    if (r.backoff_initial > r.backoff_max) {
        fail_across(file,
                    {"receiver.backoff_initial_ms", "receiver.backoff_max_ms"},
                    "the first reopen delay must not exceed the longest one");
    }
}

}  // namespace zstar::daemon
