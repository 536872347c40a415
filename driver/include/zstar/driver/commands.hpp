// Encoder for the host-to-receiver commands the driver may send, each with its expected reply.
// Forbidden commands (Z bootloader, h NetNum, Q calibration, k flash write, a channel, hex digits)
// have no encoder, so they cannot be sent by construction.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string_view>

#include "zstar/driver/frame.hpp"
#include "zstar/driver/receiver_config.hpp"

namespace zstar::driver {

struct Command {
    std::array<std::uint8_t, 3> bytes{};
    std::uint8_t size = 0;
    ReplySpec reply;        ///< length 0: the command has no reply
    std::string_view name;  ///< for logs: "stop-burst", "handshake-8bit", ...

    [[nodiscard]] std::span<const std::uint8_t> wire() const noexcept {
        return {bytes.data(), size};
    }
};

namespace command {
Command stop_burst();                                        ///< `x` -> `X`
Command select_mode(const ReceiverConfig& config);           ///< `R` -> `N`, or `r` -> `z`/`Z`
Command hello();                                             ///< `C` -> `c`
Command read_connected();                                    ///< `n` -> idx, mask(2)
Command focus(std::uint8_t sensor, IndexEncoding encoding);  ///< `N` idx -> `n` byte
Command identify();                                          ///< `W` -> 5 bytes
Command calibration(bool mode16);                            ///< `K` -> 9 or 15 bytes
Command start_burst(std::uint16_t mask, bool msb_first);     ///< `X` mask -> `x` mask
Command poll_extended();                                     ///< `v` -> 17 bytes
Command read_info();                                         ///< `I` -> text
}  // namespace command

/// True for bytes the driver must never put on the wire as a command letter.
[[nodiscard]] bool is_forbidden_command(std::uint8_t byte) noexcept;

/// Decodes a 16-bit mask from two reply bytes in the configured byte order.
[[nodiscard]] std::uint16_t decode_mask(std::uint8_t first,
                                        std::uint8_t second,
                                        bool msb_first) noexcept;

}  // namespace zstar::driver
