// JSON-lines codec for the client protocol: one object per line, each with "class".
#pragma once

#include <string>

#include "zstar/proto/messages.hpp"

namespace zstar::proto {

/// One line, terminated by '\n'. Floats print with enough digits to round-trip; the output
/// depends only on the message (deterministic).
std::string encode(const Message& message);

/// The "class" name of a message ("VERSION", "SAMPLE", "STROKE_START", ...).
const char* class_name(const Message& message) noexcept;

}  // namespace zstar::proto
