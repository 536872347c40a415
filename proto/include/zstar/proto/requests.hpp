// Client requests of protocol v1 (`?NAME;` or `?NAME={json};`, one per line) and the sans-I/O
// line decoder that splits a client's byte stream into bounded lines.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace zstar::proto {

/// Longest request line accepted, newline excluded (PROTOCOL.md).
inline constexpr std::size_t kMaxRequestBytes = 4096;

/// ?WATCH={...}; — a client's subscription policy. Absent fields keep their current value;
/// unknown fields are ignored (forward compatibility).
struct WatchRequest {
    std::optional<bool> enable;
    std::optional<bool> samples;
    std::optional<bool> positions;
    std::optional<bool> strokes;
    std::optional<int> sensor;   ///< -1 = all sensors
    std::optional<double> rate;  ///< Hz limit for SAMPLE/POSITION; 0 = every sample
    std::optional<bool> path;    ///< include trajectories in STROKE

    bool operator==(const WatchRequest&) const = default;
};
struct DevicesRequest {
    bool operator==(const DevicesRequest&) const = default;
};
/// ?STATUS; or ?STATUS={...}; (unknown fields are ignored, as in WATCH).
struct StatusRequest {
    /// `"clients":true` (1.2): `per_client` lists every connection, not only the asking one.
    /// That reply grows with the number of clients, so the server charges it more of the
    /// client's request budget (PROTOCOL.md, "Request rate").
    bool clients = false;

    bool operator==(const StatusRequest&) const = default;
};
struct PollRequest {
    bool operator==(const PollRequest&) const = default;
};
struct VersionRequest {
    bool operator==(const VersionRequest&) const = default;
};
/// ?STROKES; or ?STROKES={...}; (1.4): the last finished STROKE lines the daemon keeps, oldest
/// first, then a STROKES summary (PROTOCOL.md). Absent fields take the defaults; unknown fields
/// are ignored, as in WATCH.
struct StrokesRequest {
    std::optional<std::uint32_t> last;  ///< at most this many, 1 or more; default: all kept
    std::optional<int> sensor;          ///< only this sensor, -1 = all (the default)
    std::optional<bool> path;           ///< with `path` (the default true)

    bool operator==(const StrokesRequest&) const = default;
};

/// A line that is not a valid request: `reason` is what the ERROR message says.
struct BadRequest {
    std::string reason;

    bool operator==(const BadRequest&) const = default;
};

using Request = std::variant<WatchRequest,
                             DevicesRequest,
                             StatusRequest,
                             PollRequest,
                             VersionRequest,
                             StrokesRequest,
                             BadRequest>;

/// Parses one line (without its newline). Never throws: malformed JSON, unknown names, wrong
/// types and out-of-range values give BadRequest with a message naming the problem (the
/// client's text is quoted at most 32 bytes, printable ASCII only). A bare `?WATCH;` means
/// `?WATCH={"enable":true};`. Surrounding whitespace is ignored; a JSON body must be an object.
Request parse_request(std::string_view line);

/// The line a client sends for `request`, '\n' included: `?NAME;`, or `?NAME={...};` with only
/// the fields that are set (WATCH, STROKES: their optionals; STATUS: `"clients":true`), so that
/// parse_request() of it gives `request` back whenever the values are in the ranges it accepts
/// (others are sent as they are, and answered with an ERROR). A BadRequest, which is nothing to
/// send, gives "\n": a blank line, which the daemon ignores.
std::string encode(const Request& request);

/// Splits a byte stream into lines. A line longer than kMaxRequestBytes is reported once as
/// Overlong and its bytes are skipped up to the next newline. Bounded memory, no exceptions.
class LineDecoder {
public:
    enum class Status { Line, Overlong };
    struct Item {
        Status status = Status::Line;
        std::string line;  ///< for Line: the text without '\n' (a trailing '\r' is removed)
    };

    explicit LineDecoder(std::size_t max_line = kMaxRequestBytes)
        : max_line_(max_line) {}
    void feed(std::span<const char> bytes);
    [[nodiscard]] std::optional<Item> next();
    [[nodiscard]] std::size_t buffered() const noexcept { return buffer_.size() - head_; }
    /// Bytes dropped so far from the overlong line still being received (0 when none).
    [[nodiscard]] std::uint64_t skipping() const noexcept { return skipped_; }

private:
    std::size_t max_line_;
    std::string buffer_;
    std::size_t head_ = 0;
    bool skipping_ = false;       ///< inside an overlong line, dropping bytes until '\n'
    std::size_t line_start_ = 0;  ///< where the incomplete line starts in buffer_
    std::uint64_t skipped_ = 0;
    std::deque<std::size_t> overlong_at_;  ///< offsets (line boundaries) of Overlong reports
};

}  // namespace zstar::proto
