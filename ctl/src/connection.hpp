// A blocking client connection to zstard's Unix socket: connect with a message a user can act
// on, send requests, read JSON lines with a timeout (plain POSIX AF_UNIX + poll()).
#pragma once

#include <chrono>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <string_view>

namespace zstar::ctl {

/// What to tell the user when connect() on `path` failed with `err` (an errno value), e.g.
/// "zstard is not running (no socket at PATH); start it with `zstard` or `systemctl start zstard`".
std::string connect_error_message(const std::string& path, int err);

/// connect() failed; what() is connect_error_message().
class ConnectError : public std::runtime_error {
public:
    ConnectError(const std::string& path, int err)
        : std::runtime_error(connect_error_message(path, err))
        , error_(err) {}
    [[nodiscard]] int error() const noexcept { return error_; }

private:
    int error_;
};

/// One stream connection. Move-only; owns the socket. Not thread-safe: one thread reads and
/// writes at a time (the calibration reader thread owns it after the request is sent).
class Connection {
public:
    /// Connects to `path`. Throws ConnectError (daemon absent, permission denied, ...).
    explicit Connection(const std::string& path);
    ~Connection();
    Connection(Connection&& other) noexcept;
    Connection& operator=(Connection&& other) noexcept;
    Connection(const Connection&) = delete;
    Connection& operator=(const Connection&) = delete;

    /// Writes all of `text` (a request such as "?STATUS;\n"). Throws std::runtime_error when the
    /// daemon has gone away.
    void send(std::string_view text);

    enum class Read {
        Line,     ///< `line` holds one line, without '\n' (and without a trailing '\r')
        Timeout,  ///< nothing complete within the timeout (also after EINTR)
        Closed,   ///< the daemon closed the connection (or it failed)
    };
    /// Waits at most `timeout` for the next line. A partial line at end of stream is dropped.
    Read read_line(std::string& line, std::chrono::milliseconds timeout);

    [[nodiscard]] int fd() const noexcept { return fd_; }

private:
    bool take_line(std::string& line);

    int fd_ = -1;
    std::string buffer_;
    std::size_t head_ = 0;  ///< start of the unread part of buffer_
    bool closed_ = false;
};

}  // namespace zstar::ctl
