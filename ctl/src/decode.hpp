// Tolerant decoding of the daemon's JSON lines into zstar::proto structs: unknown fields and
// classes are ignored, missing or mistyped fields keep their defaults (PROTOCOL.md
// compatibility rules), so a newer daemon never breaks this client.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "zstar/proto/messages.hpp"

#include <nlohmann/json.hpp>

namespace zstar::ctl {

/// One server line: its "class" (empty if absent) and the whole object.
struct ServerLine {
    std::string cls;
    nlohmann::ordered_json json;
};

/// Parses one line. nullopt if it is not a JSON object (never throws).
std::optional<ServerLine> parse_server_line(std::string_view line);

proto::Version decode_version(const nlohmann::ordered_json& j);
proto::Sample decode_sample(const nlohmann::ordered_json& j);
proto::StrokeStart decode_stroke_start(const nlohmann::ordered_json& j);
proto::Position decode_position(const nlohmann::ordered_json& j);
/// `path` is filled when the message carries one (rows of [t, x, y, z]; bad rows skipped).
proto::Stroke decode_stroke(const nlohmann::ordered_json& j);
proto::Gap decode_gap(const nlohmann::ordered_json& j);
proto::Device decode_device(const nlohmann::ordered_json& j);
proto::Error decode_error(const nlohmann::ordered_json& j);

}  // namespace zstar::ctl
