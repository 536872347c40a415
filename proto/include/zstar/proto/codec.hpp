// JSON-lines codec for the client protocol: one object per line, each with "class". encode() is
// the daemon's half, decode() the client's.
#pragma once

#include <string>
#include <string_view>
#include <variant>

#include "zstar/proto/messages.hpp"

namespace zstar::proto {

/// One line, terminated by '\n'. Floats print with enough digits to round-trip; the output
/// depends only on the message (deterministic).
std::string encode(const Message& message);
/// The same line built as an nlohmann::ordered_json tree and dumped. encode() writes the
/// per-sample and per-stroke messages (SAMPLE, STROKE_START, POSITION, STROKE, GAP) directly and
/// the others through this; both give the same bytes (codec_test checks it).
std::string encode_json(const Message& message);

/// The "class" name of a message ("VERSION", "SAMPLE", "STROKE_START", ...).
const char* class_name(const Message& message) noexcept;

/// A JSON object whose "class" this library does not know, such as a newer daemon's message: a
/// client skips it (PROTOCOL.md). `name` is the class as sent, "" when it is absent or not a
/// string.
struct UnknownClass {
    std::string name;

    bool operator==(const UnknownClass&) const = default;
};

/// A line that is not one JSON object: not JSON, a truncated line, an array, a number...
struct NotAnObject {
    bool operator==(const NotAnObject&) const = default;
};

using Decoded = std::variant<Message, UnknownClass, NotAnObject>;

/// Decodes one line of the daemon (a trailing '\n' or "\r\n" may be left on), as tolerantly as
/// PROTOCOL.md asks of clients, so that a newer daemon never breaks an older client:
/// - unknown fields are ignored; an unknown class gives UnknownClass;
/// - a field that is absent, null or of the wrong type keeps the default of its struct member,
///   except where the message says more: a STROKE's `press` and `release` default to `t_start`
///   and `t_end`, its `distance` to the horizontal length of `displacement`, its `confidence` to
///   1 (no reason given), its `uncertainty` (1.5) to none (also for a negative or non-finite
///   value); VERSION's `proto_major` and `proto_minor` to 0 (unknown: a client must
///   not take a banner without them for its own protocol);
/// - integer fields take JSON integers within the member's range only (3.0, -1 for a sensor or
///   2^32 for a stroke number keep the default); a literal beyond a double's range (1e400)
///   makes the whole line NotAnObject, as the JSON parser refuses it;
/// - booleans also accept a number (non-zero is true) and a string (non-empty is true: gpsd's
///   DEVICE `activated` is a time stamp);
/// - `acc`, `position`, `displacement`: the first three elements, each non-number read as 0;
/// - list members keep only their well-formed entries: `reasons` its strings, DEVICE `sensors`
///   its integers, STROKE `path` its rows of at least four numbers `[t, x, y, z]`, DEVICES,
///   POLL and `per_client` their objects (the nested objects' own "class" is not checked);
/// - optional members (`path`, `time`, USB details, `igtl_clients`, `recording`) are set only
///   when the field is present and usable; `vendor_id` and `product_id` are 1-4 hex digits as
///   the daemon prints them ("15a2", a "0x" prefix allowed) or an integer 0..65535.
/// Never throws. For every message m that encode() accepts (finite numbers, valid UTF-8),
/// decode(encode(m)) holds m again.
Decoded decode(std::string_view line);

}  // namespace zstar::proto
