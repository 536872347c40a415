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
inline constexpr int kProtoMinor = 0;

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

using Message = std::variant<Version, Sample, StrokeStart, Position, Stroke, Gap, Error>;

}  // namespace zstar::proto
