// Command encoder: bytes and reply shapes from docs/receiver-protocol.md sections 3 and 10; the
// recogniser that maps host bytes back to the encoders.
#include "zstar/driver/commands.hpp"

#include <algorithm>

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

/// Wire size of a forbidden command. The driver has no encoder for them, but a capture could
/// still hold one (written by another program); counting its parameters, as documented in
/// docs/receiver-protocol.md section 3 (and consumed the same way by the fake), keeps them from
/// being read as command letters.
std::size_t forbidden_size(std::uint8_t letter, bool mode16) noexcept {
    switch (letter) {
        case 'h':
            return 3;  // `h` netnum(u16), section 3.2
        case 'a':      // `a` channel, section 3.2
        case 'Q':      // `Q` `Q`, section 3.1 (the second byte is INF)
            return 2;
        case 'k':
            return mode16 ? 13 : 7;  // `k` + 6 u8, or 6 u16 in 16-bit mode, section 3.1
        default:
            return 1;  // `Z` and the hex digits take no parameter
    }
}

/// The sensor index of an `N` parameter in either IndexEncoding (the two ranges are disjoint).
std::optional<std::uint8_t> decode_index(std::uint8_t param) noexcept {
    if (param <= 0x0FU) {
        return param;
    }
    if (param >= '0' && param <= '9') {
        return static_cast<std::uint8_t>(param - '0');
    }
    if (param >= 'A' && param <= 'F') {
        return static_cast<std::uint8_t>(param - 'A' + 10);
    }
    return std::nullopt;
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

Recognised recognise(std::span<const std::uint8_t> host_bytes, const ReceiverConfig& config) {
    Recognised out;
    if (host_bytes.empty()) {
        return out;
    }
    const std::uint8_t letter = host_bytes[0];
    std::optional<Command> cmd;
    // Wire size; for commands with parameters it comes from the encoder called with any
    // parameter, before the parameters are read.
    std::size_t size = 1;
    switch (letter) {
        case 'x':
            cmd = stop_burst();
            break;
        case 'R':
        case 'r': {
            ReceiverConfig mode = config;
            mode.mode16 = letter == 'r';
            cmd = select_mode(mode);
            break;
        }
        case 'C':
            cmd = hello();
            break;
        case 'n':
            cmd = read_connected();
            break;
        case 'N':
            size = focus(0, IndexEncoding::Raw).size;
            if (host_bytes.size() >= size) {
                if (const auto index = decode_index(host_bytes[1])) {
                    out.sensor = *index;
                    cmd = focus(*index,
                                host_bytes[1] <= 0x0FU ? IndexEncoding::Raw : IndexEncoding::Ascii);
                }
            }
            break;
        case 'W':
            cmd = identify();
            break;
        case 'K':
            cmd = calibration(config.mode16);
            break;
        case 'X':
            size = start_burst(0, config.mask_msb_first).size;
            if (host_bytes.size() >= size) {
                out.mask = decode_mask(host_bytes[1], host_bytes[2], config.mask_msb_first);
                cmd = start_burst(out.mask, config.mask_msb_first);
            }
            break;
        case 'v':
            cmd = poll_extended();
            break;
        case 'I':
            cmd = read_info();
            break;
        default:
            // A letter the driver never sends: without an encoder its parameters are unknown
            // (only the forbidden ones have a documented count), so it takes its one byte.
            size = is_forbidden_command(letter) ? forbidden_size(letter, config.mode16) : 1;
            break;
    }
    if (cmd) {
        size = cmd->size;
    }
    if (host_bytes.size() < size) {
        out.consumed = host_bytes.size();
        out.truncated = true;
        return out;
    }
    out.consumed = size;
    // Decoding then encoding must give the bytes back; anything else is not the encoder's.
    if (cmd && std::equal(cmd->wire().begin(), cmd->wire().end(), host_bytes.begin())) {
        out.command = cmd;
    }
    return out;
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
