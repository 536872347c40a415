// Client requests (`?NAME;` / `?NAME={json};`): parsed for the daemon, encoded for clients; and
// the bounded line decoder.
#include "zstar/proto/requests.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>

#include <nlohmann/json.hpp>

#include "zstar/sensors.hpp"

namespace zstar::proto {
namespace {

using json = nlohmann::json;

/// Highest WATCH rate accepted, Hz (well above the 120 Hz sample rate).
constexpr double kMaxRate = 1000.0;
/// Highest STROKES `last` accepted: anything that fits the member.
constexpr std::uint64_t kMaxStrokesLast = 0xFFFFFFFFU;
/// Longest piece of the client's text quoted back in an ERROR message.
constexpr std::size_t kMaxQuoted = 32;

bool is_space(char c) noexcept {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

std::string_view trim(std::string_view s) noexcept {
    while (!s.empty() && is_space(s.front())) {
        s.remove_prefix(1);
    }
    while (!s.empty() && is_space(s.back())) {
        s.remove_suffix(1);
    }
    return s;
}

/// The client's text made safe to quote: bounded, printable ASCII only.
std::string quote(std::string_view s) {
    std::string out;
    const std::size_t n = std::min(s.size(), kMaxQuoted);
    out.reserve(n + 3);
    for (std::size_t i = 0; i < n; ++i) {
        const auto u = static_cast<unsigned char>(s[i]);
        out.push_back(u >= 0x20 && u < 0x7F ? s[i] : '?');
    }
    if (s.size() > n) {
        out += "...";
    }
    return out;
}

BadRequest bad(std::string reason) {
    return BadRequest{std::move(reason)};
}

/// Reads an optional boolean field of request `request`; false (with `error` set) on a wrong
/// type.
bool read_bool(const json& body,
               const char* name,
               std::optional<bool>& out,
               std::string& error,
               const char* request = "WATCH") {
    const auto it = body.find(name);
    if (it == body.end()) {
        return true;
    }
    if (!it->is_boolean()) {
        error = std::string(request) + ": \"" + name + "\" must be true or false";
        return false;
    }
    out = it->get<bool>();
    return true;
}

/// Reads an optional sensor index field (-1 = all, 0..15); false (with `error` set) otherwise.
/// Integers only: 3.0 or 1e300 are refused rather than silently converted.
bool read_sensor(const json& body,
                 std::optional<int>& out,
                 std::string& error,
                 const char* request) {
    const auto it = body.find("sensor");
    if (it == body.end()) {
        return true;
    }
    bool ok = false;
    if (it->is_number_unsigned()) {
        const auto v = it->get<std::uint64_t>();
        ok = v <= static_cast<std::uint64_t>(kMaxSensorIndex);
        if (ok) {
            out = static_cast<int>(v);
        }
    } else if (it->is_number_integer()) {
        const auto v = it->get<std::int64_t>();
        ok = v >= -1 && v <= kMaxSensorIndex;
        if (ok) {
            out = static_cast<int>(v);
        }
    }
    if (!ok) {
        error = std::string(request) + ": \"sensor\" must be an integer from -1 (all) to 15";
    }
    return ok;
}

Request parse_watch(const json& body) {
    WatchRequest w;
    std::string error;
    if (!read_bool(body, "enable", w.enable, error) ||
        !read_bool(body, "samples", w.samples, error) ||
        !read_bool(body, "positions", w.positions, error) ||
        !read_bool(body, "strokes", w.strokes, error) || !read_bool(body, "path", w.path, error)) {
        return bad(std::move(error));
    }
    if (!read_sensor(body, w.sensor, error, "WATCH")) {
        return bad(std::move(error));
    }
    if (const auto it = body.find("rate"); it != body.end()) {
        if (!it->is_number()) {
            return bad("WATCH: \"rate\" must be a number of Hz (0 = every sample)");
        }
        const double v = it->get<double>();
        if (!std::isfinite(v) || v < 0 || v > kMaxRate) {
            return bad("WATCH: \"rate\" must be from 0 to 1000 Hz");
        }
        w.rate = v;
    }
    return w;
}

Request parse_status(const std::optional<json>& body) {
    StatusRequest r;
    if (!body) {
        return r;
    }
    std::optional<bool> clients;
    std::string error;
    if (!read_bool(*body, "clients", clients, error, "STATUS")) {
        return bad(std::move(error));
    }
    r.clients = clients.value_or(false);
    return r;
}

Request parse_strokes(const std::optional<json>& body) {
    StrokesRequest r;
    if (!body) {
        return r;
    }
    std::string error;
    if (!read_bool(*body, "path", r.path, error, "STROKES") ||
        !read_sensor(*body, r.sensor, error, "STROKES")) {
        return bad(std::move(error));
    }
    if (const auto it = body->find("last"); it != body->end()) {
        // A positive integer that fits 32 bits; more than the daemon keeps means all it keeps.
        if (!it->is_number_unsigned() || it->get<std::uint64_t>() == 0 ||
            it->get<std::uint64_t>() > kMaxStrokesLast) {
            return bad("STROKES: \"last\" must be an integer from 1 to 4294967295");
        }
        r.last = static_cast<std::uint32_t>(it->get<std::uint64_t>());
    }
    return r;
}

}  // namespace

Request parse_request(std::string_view line) {
    try {
        const std::string_view text = trim(line);
        if (text.empty()) {
            return bad("empty request");
        }
        if (text.front() != '?') {
            return bad("requests start with '?': " + quote(text));
        }
        if (text.back() != ';') {
            return bad("request must end with ';': " + quote(text));
        }
        const std::string_view inner = text.substr(1, text.size() - 2);
        const std::size_t eq = inner.find('=');
        const std::string_view name = inner.substr(0, eq);
        std::optional<json> body;
        if (eq != std::string_view::npos) {
            const std::string_view payload = inner.substr(eq + 1);
            json parsed = json::parse(payload.begin(), payload.end(), nullptr, false);
            if (parsed.is_discarded()) {
                return bad("malformed JSON in ?" + quote(name));
            }
            if (!parsed.is_object()) {
                return bad("?" + quote(name) + "= must be followed by a JSON object");
            }
            body = std::move(parsed);
        }
        if (name == "WATCH") {
            if (!body) {
                // gpsd's bare ?WATCH; means "start watching with the current policy".
                WatchRequest w;
                w.enable = true;
                return w;
            }
            return parse_watch(*body);
        }
        if (name == "DEVICES") {
            return DevicesRequest{};
        }
        if (name == "STATUS") {
            return parse_status(body);
        }
        if (name == "POLL") {
            return PollRequest{};
        }
        if (name == "VERSION") {
            return VersionRequest{};
        }
        if (name == "STROKES") {
            return parse_strokes(body);
        }
        return bad("unknown request ?" + quote(name));
    } catch (...) {
        // Only std::bad_alloc can get here (the JSON parser runs without exceptions).
        return BadRequest{};
    }
}

namespace {

/// `?NAME;`, or `?NAME={body};` when the body has any field.
std::string request_line(const char* name, const nlohmann::ordered_json& body) {
    std::string line = std::string("?") + name;
    if (!body.empty()) {
        line += '=';
        line += body.dump();
    }
    line += ";\n";
    return line;
}

std::string encode_request(const WatchRequest& w) {
    // The booleans first, then sensor and rate: the order zstarctl has always sent.
    nlohmann::ordered_json body = nlohmann::ordered_json::object();
    const auto put = [&body](const char* name, const auto& value) {
        if (value) {
            body[name] = *value;
        }
    };
    put("enable", w.enable);
    put("samples", w.samples);
    put("positions", w.positions);
    put("strokes", w.strokes);
    put("path", w.path);
    put("sensor", w.sensor);
    put("rate", w.rate);
    // Even with no field set the body stays: a bare ?WATCH; would mean {"enable":true}.
    return "?WATCH=" + body.dump() + ";\n";
}

std::string encode_request(const DevicesRequest&) {
    return request_line("DEVICES", {});
}

std::string encode_request(const StatusRequest& r) {
    nlohmann::ordered_json body = nlohmann::ordered_json::object();
    if (r.clients) {  // false is the server's default: left out
        body["clients"] = true;
    }
    return request_line("STATUS", body);
}

std::string encode_request(const PollRequest&) {
    return request_line("POLL", {});
}

std::string encode_request(const VersionRequest&) {
    return request_line("VERSION", {});
}

std::string encode_request(const StrokesRequest& r) {
    nlohmann::ordered_json body = nlohmann::ordered_json::object();
    if (r.last) {
        body["last"] = *r.last;
    }
    if (r.sensor) {
        body["sensor"] = *r.sensor;
    }
    if (r.path) {
        body["path"] = *r.path;
    }
    return request_line("STROKES", body);
}

std::string encode_request(const BadRequest&) {
    return "\n";
}

}  // namespace

std::string encode(const Request& request) {
    return std::visit([](const auto& r) { return encode_request(r); }, request);
}

void LineDecoder::feed(std::span<const char> bytes) {
    // Compact: lines already returned by next() are dropped before appending.
    if (head_ > 0) {
        buffer_.erase(0, head_);
        for (auto& mark : overlong_at_) {
            mark -= head_;
        }
        line_start_ -= head_;
        head_ = 0;
    }
    // One byte beyond the cap is kept for a '\r' before the '\n'; next() checks the exact length.
    const std::size_t limit = max_line_ + 1;
    while (!bytes.empty()) {
        const auto nl = std::find(bytes.begin(), bytes.end(), '\n');
        const bool complete = nl != bytes.end();
        const auto segment = static_cast<std::size_t>(nl - bytes.begin());
        if (skipping_) {
            if (!complete) {
                skipped_ += segment;
                return;  // the rest of an overlong line: dropped
            }
            skipping_ = false;
            skipped_ = 0;
        } else if (buffer_.size() - line_start_ + segment > limit) {
            skipped_ = complete ? 0 : buffer_.size() - line_start_ + segment;
            buffer_.resize(line_start_);
            overlong_at_.push_back(line_start_);
            skipping_ = !complete;
            if (!complete) {
                return;
            }
        } else {
            buffer_.append(bytes.data(), segment);
            if (complete) {
                buffer_.push_back('\n');
                line_start_ = buffer_.size();
            }
        }
        bytes = complete ? bytes.subspan(segment + 1) : std::span<const char>{};
    }
}

std::optional<LineDecoder::Item> LineDecoder::next() {
    if (!overlong_at_.empty() && overlong_at_.front() == head_) {
        overlong_at_.pop_front();
        return Item{Status::Overlong, {}};
    }
    if (head_ >= line_start_) {
        return std::nullopt;  // no complete line
    }
    const std::size_t nl = buffer_.find('\n', head_);
    std::size_t end = nl;
    if (end > head_ && buffer_[end - 1] == '\r') {
        --end;
    }
    Item item;
    if (end - head_ > max_line_) {
        item.status = Status::Overlong;
    } else {
        item.line.assign(buffer_, head_, end - head_);
    }
    head_ = nl + 1;
    return item;
}

}  // namespace zstar::proto
