// Command encoder: bytes and reply shapes from docs/receiver-protocol.md sections 3 and 10.
#include "zstar/driver/commands.hpp"

namespace zstar::driver {
namespace {

Command make(std::string_view name, std::initializer_list<std::uint8_t> bytes, ReplySpec reply) {
    Command c;
    c.name = name;
    for (auto b : bytes) {
        c.bytes[c.size++] = b;
    }
    c.reply = reply;
    return c;
}

std::uint8_t high(std::uint16_t v) {
    return static_cast<std::uint8_t>(v >> 8U);
}
std::uint8_t low(std::uint16_t v) {
    return static_cast<std::uint8_t>(v & 0xFFU);
}

}  // namespace

namespace command {

Command stop_burst() {
    return make("stop-burst", {'x'}, ReplySpec::with_lead(1, {'X'}));
}

Command select_mode(const ReceiverConfig& config) {
    if (!config.mode16) {
        return make("handshake-8bit", {'R'}, ReplySpec::with_lead(1, {'N'}));
    }
    ReplySpec reply;
    reply.length = 1;
    for (char c : config.r_replies) {
        reply.first_bytes.set(static_cast<unsigned char>(c));
    }
    return make("handshake-16bit", {'r'}, reply);
}

Command hello() {
    return make("hello", {'C'}, ReplySpec::with_lead(1, {'c'}));
}

// `n` has no echo letter: the focused index (0..15) comes first, which keeps `[`/`{` apart.
Command read_connected() {
    return make("read-connected", {'n'}, ReplySpec::data(3, 0x0F));
}

Command focus(std::uint8_t sensor, IndexEncoding encoding) {
    const auto nibble = static_cast<std::uint8_t>(sensor & 0x0FU);
    std::uint8_t param = nibble;
    if (encoding == IndexEncoding::Ascii) {
        param = static_cast<std::uint8_t>(nibble < 10 ? '0' + nibble : 'A' + (nibble - 10));
    }
    return make("focus", {'N', param}, ReplySpec::with_lead(2, {'n'}));
}

Command identify() {
    return make("identify", {'W'}, ReplySpec::data(5));
}

Command calibration(bool mode16) {
    return make("calibration", {'K'}, ReplySpec::with_lead(mode16 ? 15 : 9, {'X'}));
}

Command start_burst(std::uint16_t mask, bool msb_first) {
    const std::uint8_t first = msb_first ? high(mask) : low(mask);
    const std::uint8_t second = msb_first ? low(mask) : high(mask);
    return make("start-burst", {'X', first, second}, ReplySpec::with_lead(3, {'x'}));
}

Command poll_extended() {
    return make("poll", {'v'}, ReplySpec::with_lead(17, {'x'}));
}

Command read_info() {
    return make("info", {'I'}, ReplySpec::free_text(256));
}

}  // namespace command

bool is_forbidden_command(std::uint8_t byte) noexcept {
    switch (byte) {
        case 'Z':  // bootloader: the stick re-enumerates as another device
        case 'h':  // rewrites the NetNum in flash
        case 'Q':  // interactive self-calibration
        case 'k':  // writes calibration to the sensor's flash
        case 'a':  // changes the RF channel
            return true;
        default:
            // Bare hex digits were "force RF channel" debug commands on the original ZSTAR.
            return byte >= '0' && byte <= '9';
    }
}

std::uint16_t decode_mask(std::uint8_t first, std::uint8_t second, bool msb_first) noexcept {
    const auto hi = msb_first ? first : second;
    const auto lo = msb_first ? second : first;
    return static_cast<std::uint16_t>((static_cast<unsigned>(hi) << 8U) | lo);
}

}  // namespace zstar::driver
