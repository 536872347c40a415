// Client protocol v1 messages (normative spec: proto/PROTOCOL.md). Plain structs, SI units:
// metres, seconds of device time, m/s^2.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace zstar::proto {

inline constexpr int kProtoMajor = 1;
inline constexpr int kProtoMinor = 1;  ///< 1.1: STATUS recording, igtl_clients

struct Version {
    std::string release;
    int proto_major = kProtoMajor;
    int proto_minor = kProtoMinor;
};

struct Sample {
    unsigned sensor = 0;
    double t = 0;                 ///< device seconds
    std::array<double, 3> acc{};  ///< m/s^2, body frame, gravity included
    unsigned buttons = 0;         ///< bit i = button i+1
    bool interpolated = false;    ///< filled in for a lost sample
};

struct StrokeStart {
    unsigned sensor = 0;
    std::uint32_t stroke = 0;
    double t = 0;
};

struct Position {
    unsigned sensor = 0;
    std::uint32_t stroke = 0;
    double t = 0;
    std::array<double, 3> position{};  ///< m, navigation frame
    bool provisional = true;
};

struct PathPoint {
    double t = 0;
    std::array<double, 3> p{};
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
    std::vector<std::string> reasons;  ///< why confidence was lowered
    std::optional<std::vector<PathPoint>> path;
    std::optional<std::string> time;  ///< wall clock, ISO 8601 (daemon only)
};

/// Samples lost by the radio link and filled in by interpolation.
struct Gap {
    unsigned sensor = 0;
    std::uint64_t first_seq = 0;
    std::uint64_t samples = 0;
};

struct Error {
    std::string message;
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
};

struct Devices {
    std::vector<Device> devices;
};

struct ClientStatus {
    std::uint64_t id = 0;
    std::uint64_t sent = 0;     ///< messages queued to it
    std::uint64_t dropped = 0;  ///< SAMPLE/POSITION dropped because its queue was full
    std::uint64_t skipped = 0;  ///< SAMPLE/POSITION left out by its WATCH rate (by request)
    std::uint64_t queued_bytes = 0;
};

/// The daemon's capture file (--record), in STATUS.
struct Recording {
    bool active = false;  ///< writing (false once stopped, e.g. by a full disk)
    std::string path;     ///< the file written (never an existing file: see driver/CAPTURE.md)
    std::uint64_t bytes = 0;
    std::string stopped;  ///< why it stopped ("" while active)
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
    std::vector<ClientStatus> per_client;
    std::optional<std::uint64_t> igtl_clients;  ///< OpenIGTLink clients, when it is on (1.1)
    std::optional<Recording> recording;          ///< when recording is configured (1.1)
};

/// Latest sample and live position per sensor (?POLL;).
struct Poll {
    double time = 0;  ///< wall clock, seconds since the Unix epoch
    std::vector<Sample> samples;
    std::vector<Position> positions;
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
                             Poll>;

}  // namespace zstar::proto
