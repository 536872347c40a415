// libFuzzer target: proto::decode on arbitrary daemon lines, checked against nlohmann-json's own
// reading of the line and against proto::encode.
//
// Input: the whole input is one line. Oracles (see README.md):
// - decode never throws;
// - NotAnObject exactly when nlohmann-json does not parse the line as an object; UnknownClass
//   exactly when its "class" is absent, not a string, or no class this library knows (the
//   name kept), otherwise a message of that class;
// - a decoded message encodes to one line, which decodes back to the same message (so the
//   tolerant reading never produces what the encoder cannot write, such as a non-finite number).
#include <cstddef>
#include <cstdint>
#include <exception>
#include <iterator>
#include <string>
#include <string_view>
#include <variant>

#include <nlohmann/json.hpp>

#include "zstar/proto/codec.hpp"

#include "fuzz_check.hpp"

namespace zstar::proto {
namespace {

using fuzz::check;

/// The class names of Message, in variant order (independent of class_name()).
constexpr std::string_view kClasses[] = {"VERSION",
                                         "SAMPLE",
                                         "STROKE_START",
                                         "POSITION",
                                         "STROKE",
                                         "GAP",
                                         "ERROR",
                                         "WATCH",
                                         "DEVICE",
                                         "DEVICES",
                                         "STATUS",
                                         "POLL",
                                         "STROKES"};
static_assert(std::size(kClasses) == std::variant_size_v<Message>);

/// The index in Message of class `name`, or -1.
int class_index(std::string_view name) {
    for (std::size_t i = 0; i < std::size(kClasses); ++i) {
        if (kClasses[i] == name) {
            return static_cast<int>(i);
        }
    }
    return -1;
}

void check_against_reference(std::string_view line, const Decoded& decoded) {
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (!j.is_object()) {
        check(std::holds_alternative<NotAnObject>(decoded), "a non-object decoded as an object");
        return;
    }
    check(!std::holds_alternative<NotAnObject>(decoded), "an object decoded as NotAnObject");
    const auto cls = j.find("class");
    const bool named = cls != j.end() && cls->is_string();
    const int index = named ? class_index(cls->get_ref<const std::string&>()) : -1;
    if (index < 0) {
        const auto* unknown = std::get_if<UnknownClass>(&decoded);
        check(unknown != nullptr, "an unknown class decoded as a message");
        check(unknown->name == (named ? cls->get_ref<const std::string&>() : std::string()),
              "UnknownClass lost the class name");
        return;
    }
    const auto* message = std::get_if<Message>(&decoded);
    check(message != nullptr, "a known class not decoded as a message");
    check(static_cast<int>(message->index()) == index, "decoded as the wrong class");
}

void check_round_trip(const Message& message) {
    std::string line;
    try {
        line = encode(message);
    } catch (const std::exception&) {
        check(false, "encode threw on a decoded message");
    }
    check(!line.empty() && line.back() == '\n' && line.find('\n') == line.size() - 1,
          "encode did not give exactly one line");
    check(line.rfind(std::string("{\"class\":\"") + class_name(message) + "\"", 0) == 0,
          "the encoded line does not start with its class");
    const Decoded again = decode(line);
    const auto* back = std::get_if<Message>(&again);
    check(back != nullptr, "an encoded message did not decode");
    check(*back == message, "decode(encode(m)) != m");
}

}  // namespace
}  // namespace zstar::proto

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace zstar::proto;
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): bytes as chars
    const std::string_view line(reinterpret_cast<const char*>(data), size);
    Decoded decoded;
    try {
        decoded = decode(line);
    } catch (...) {
        zstar::fuzz::check(false, "decode threw");
    }
    check_against_reference(line, decoded);
    if (const auto* message = std::get_if<Message>(&decoded)) {
        check_round_trip(*message);
    }
    return 0;
}
