// Client protocol v1 messages (normative spec: proto/PROTOCOL.md). Plain structs, SI units:
// metres, seconds of device time, m/s^2. Each compares member by member, doubles exactly, so
// that a test can state decode(encode(m)) == m.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace zstar::proto {

inline constexpr int kProtoMajor = 1;
/// 1.1: STATUS recording, igtl_clients. 1.2: ?STATUS={"clients":true}; (per_client otherwise
/// only the asking client), STATUS queued_bytes and requests_limited, the request rate limit.
/// 1.3: GAP filled (every loss is a GAP), DEVICE on every link state change, stroke numbers
/// unique per sensor for the daemon's lifetime, polled readings counted in STATUS.
/// 1.4: ?STROKES; (the daemon's last finished strokes) and its STROKES summary.
/// 1.5: STROKE uncertainty. 1.6: STATUS self_calibration. 1.7: STROKE covariance.
inline constexpr int kProtoMinor = 7;

struct Version {
    std::string release;
    int proto_major = kProtoMajor;
    int proto_minor = kProtoMinor;

    bool operator==(const Version&) const = default;
};

struct Sample {
    unsigned sensor = 0;
    double t = 0;                 ///< device seconds
    std::array<double, 3> acc{};  ///< m/s^2, body frame, gravity included
    unsigned buttons = 0;         ///< bit i = button i+1
    bool interpolated = false;    ///< filled in for a lost sample

    bool operator==(const Sample&) const = default;
};

struct StrokeStart {
    unsigned sensor = 0;
    std::uint32_t stroke = 0;
    double t = 0;

    bool operator==(const StrokeStart&) const = default;
};

struct Position {
    unsigned sensor = 0;
    std::uint32_t stroke = 0;
    double t = 0;
    std::array<double, 3> position{};  ///< m, navigation frame
    bool provisional = true;

    bool operator==(const Position&) const = default;
};

struct PathPoint {
    double t = 0;
    std::array<double, 3> p{};

    bool operator==(const PathPoint&) const = default;
};

struct Stroke {
    unsigned sensor = 0;
    std::uint32_t stroke = 0;
    double t_start = 0;
    double t_end = 0;
    double press = 0;
    double release = 0;
    std::array<double, 3> displacement{};  ///< m: x, y horizontal (heading at start), z up
    double distance = 0;                   ///< m, horizontal
    double confidence = 0;
    /// m, predicted 1-sigma error of `distance` (1.5); absent from an older daemon
    std::optional<double> uncertainty;
    /// m^2, covariance of the horizontal displacement: xx, xy, yy (1.7); absent from an older
    /// daemon
    std::optional<std::array<double, 3>> covariance;
    std::vector<std::string> reasons;  ///< why confidence was lowered
    std::optional<std::vector<PathPoint>> path;
    std::optional<std::string> time;  ///< wall clock, ISO 8601 (daemon only)

    bool operator==(const Stroke&) const = default;
};

/// Samples lost by the radio link: filled in by interpolation, or (filled false, 1.3) too many
/// to fill (over 2 s): none were, and device time jumps over them.
struct Gap {
    unsigned sensor = 0;
    std::uint64_t first_seq = 0;
    std::uint64_t samples = 0;
    bool filled = true;  ///< on the wire only when false

    bool operator==(const Gap&) const = default;
};

struct Error {
    std::string message;

    bool operator==(const Error&) const = default;
};

/// The client's policy after a WATCH request (the server echoes it).
struct Watch {
    bool enable = false;
    bool samples = false;
    bool positions = true;
    bool strokes = true;
    int sensor = -1;  ///< -1 = all
    double rate = 0;  ///< Hz, 0 = every sample
    bool path = true;

    bool operator==(const Watch&) const = default;
};

/// One receiver as the daemon sees it.
struct Device {
    std::string path;        ///< tty opened (or to be opened)
    bool activated = false;  ///< open and streaming (or polling)
    std::string state;       ///< link state: absent, opening, handshaking, streaming, stale ...
    std::optional<std::uint16_t> vendor_id;
    std::optional<std::uint16_t> product_id;
    std::optional<std::string> serial;
    std::optional<std::string> usb_port;  ///< "bus-port.port"
    std::vector<unsigned> sensors;        ///< sensors streaming
    bool mode16 = false;

    bool operator==(const Device&) const = default;
};

struct Devices {
    std::vector<Device> devices;

    bool operator==(const Devices&) const = default;
};

struct ClientStatus {
    std::uint64_t id = 0;
    std::uint64_t sent = 0;     ///< messages queued to it
    std::uint64_t dropped = 0;  ///< SAMPLE/POSITION dropped because its queue was full
    std::uint64_t skipped = 0;  ///< SAMPLE/POSITION left out by its WATCH rate (by request)
    std::uint64_t queued_bytes = 0;

    bool operator==(const ClientStatus&) const = default;
};

/// The daemon's capture file (--record), in STATUS.
struct Recording {
    bool active = false;  ///< writing (false once stopped, e.g. by a full disk)
    std::string path;     ///< the file written (never an existing file: see driver/CAPTURE.md)
    std::uint64_t bytes = 0;
    std::string stopped;  ///< why it stopped ("" while active)

    bool operator==(const Recording&) const = default;
};

/// One sensor's self-calibration (1.6): where it stands and what it changes. SI: bias and
/// residuals in m/s^2, spread in radians.
struct SensorSelfCalibration {
    unsigned sensor = 0;
    std::string state;               ///< collecting, refused or ready
    bool applied = false;            ///< the refined calibration is in use for new strokes
    std::uint64_t rests = 0;         ///< usable rests
    std::uint64_t rests_needed = 0;  ///< before a fit is tried
    std::uint64_t rejected = 0;      ///< rests left out (moved, outliers)
    double spread = 0;               ///< rad, attitude spread in its narrowest direction
    double spread_needed = 0;        ///< rad
    double confidence = 0;           ///< [0, 1]: share of the held-out |a| error explained
    double residual_before = 0;    ///< m/s^2, RMS of |a| - g over the rests, configured calibration
    double residual_after = 0;     ///< m/s^2, the same with the fit
    double residual_heldout = 0;   ///< m/s^2, on held-out rests
    std::array<double, 3> bias{};  ///< m/s^2, change of the bias from the configured one
    std::array<double, 3> scale{};  ///< relative change of each axis's scale
    double cross = 0;               ///< largest cross-axis term of the change

    bool operator==(const SensorSelfCalibration&) const = default;
};

/// Self-calibration in STATUS (1.6), absent when it is off.
struct SelfCalibration {
    std::string mode;        ///< report or apply
    std::string file;        ///< where it is kept ("" when it is not)
    std::string file_error;  ///< the last problem reading or writing it ("" when none)
    std::vector<SensorSelfCalibration> sensors;

    bool operator==(const SelfCalibration&) const = default;
};

struct Status {
    std::uint64_t frames = 0;
    std::uint64_t samples = 0;
    std::uint64_t lost_frames = 0;
    std::uint64_t lost_samples = 0;
    std::uint64_t parse_errors = 0;  ///< invalid + truncated frames
    std::uint64_t bytes_discarded = 0;
    std::uint64_t reconnects = 0;
    std::uint64_t strokes = 0;
    std::uint64_t clients = 0;
    std::uint64_t clients_dropped = 0;  ///< disconnected for overflow or bad requests
    /// The asking client only, unless it sent ?STATUS={"clients":true}; (1.2): a reply that
    /// grew with the number of clients made every ?STATUS; cost every client's count.
    std::vector<ClientStatus> per_client;
    std::uint64_t queued_bytes = 0;             ///< waiting in all clients' queues now (1.2)
    std::uint64_t requests_limited = 0;         ///< requests over the per-client rate limit (1.2)
    std::optional<std::uint64_t> igtl_clients;  ///< OpenIGTLink clients, when it is on (1.1)
    std::optional<Recording> recording;         ///< when recording is configured (1.1)
    std::optional<SelfCalibration> self_calibration;  ///< unless it is off (1.6)

    bool operator==(const Status&) const = default;
};

/// Latest sample and live position per sensor (?POLL;).
struct Poll {
    double time = 0;  ///< wall clock, seconds since the Unix epoch
    std::vector<Sample> samples;
    std::vector<Position> positions;

    bool operator==(const Poll&) const = default;
};

/// The end of the answer to ?STROKES; (1.4): the `count` STROKE lines before it, oldest first,
/// were the history; the daemon keeps at most `limit` (0: it keeps none).
struct Strokes {
    std::uint32_t count = 0;
    std::uint32_t limit = 0;

    bool operator==(const Strokes&) const = default;
};

using Message = std::variant<Version,
                             Sample,
                             StrokeStart,
                             Position,
                             Stroke,
                             Gap,
                             Error,
                             Watch,
                             Device,
                             Devices,
                             Status,
                             Poll,
                             Strokes>;

}  // namespace zstar::proto
