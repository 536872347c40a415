// Where zstard's client socket is when nobody names one: the one definition shared by the
// daemon (where it listens) and clients (where they connect).
#pragma once

#include <string>
#include <string_view>

namespace zstar::proto {

/// The socket of a system-wide zstard (systemd's zstard.socket listens there).
inline constexpr std::string_view kDefaultSocketPath = "/run/zstard/zstard.sock";

/// Who asks: the daemon and its clients read different environment variables.
enum class SocketUser {
    /// `$ZSTARD_SOCKET` when set and not empty, else kDefaultSocketPath. RUNTIME_DIRECTORY is
    /// not read: systemd sets it for whatever unit a client runs in, which is not zstard's.
    Client,
    /// The first directory of `$RUNTIME_DIRECTORY` (systemd's RuntimeDirectory=, a ':'-separated
    /// list) + "/zstard.sock" when set and not empty, else kDefaultSocketPath.
    Daemon,
};

/// The socket path used when none is given (zstard --socket, zstarctl --socket). Reads the
/// environment on each call.
std::string default_socket_path(SocketUser user = SocketUser::Client);

}  // namespace zstar::proto
