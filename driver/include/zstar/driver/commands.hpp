// Encoder for the host-to-receiver commands the driver may send, each with its expected reply,
// and the recogniser that maps host bytes back to those encoders (offline decoding of captures).
// Forbidden commands (Z bootloader, h NetNum, Q calibration, k flash write, a channel, hex digits)
// have no encoder, so they cannot be sent by construction.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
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

/// What recognise() found at the start of some host bytes.
struct Recognised {
    /// The command, exactly as the encoder above produced it (`command->wire()` equals the first
    /// `consumed` bytes). Nullopt for a letter the driver never sends, for a parameter no
    /// encoder produces (an `N` index that is neither raw nor ASCII), and when truncated.
    std::optional<Command> command;
    /// Bytes this command takes on the wire: >= 1 unless the input is empty, never more than
    /// the input holds.
    std::size_t consumed = 0;
    /// The parameters are cut short by the end of the input: `consumed` is everything there
    /// was, and the same bytes with the rest appended would complete the command.
    bool truncated = false;
    std::uint8_t sensor = 0;  ///< with an `N` command: the index, decoded in either IndexEncoding
    std::uint16_t mask = 0;   ///< with an `X` command: the mask, in `mask_msb_first` order
};

/// Recognises the command at the start of `host_bytes` (what the host wrote, e.g. a capture's
/// ToDevice records). `config` gives what the bytes alone do not: the work mode for the reply of
/// `K` (and the length of the forbidden `k`), the accepted replies to `r`, the mask byte order.
/// The one place that maps command letters to the encoders: sizes and reply shapes come from
/// the encoders themselves. Reads nothing past `host_bytes`.
[[nodiscard]] Recognised recognise(std::span<const std::uint8_t> host_bytes,
                                   const ReceiverConfig& config);
}  // namespace command

/// True for bytes the driver must never put on the wire as a command letter.
[[nodiscard]] bool is_forbidden_command(std::uint8_t byte) noexcept;

/// Decodes a 16-bit mask from two reply bytes in the configured byte order.
[[nodiscard]] std::uint16_t decode_mask(std::uint8_t first,
                                        std::uint8_t second,
                                        bool msb_first) noexcept;

}  // namespace zstar::driver
