// A blocking test client for the daemon's Unix socket: connect, send request lines, read JSON
// lines with deadlines. Real sockets (no mock), for integration tests.
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

namespace zstar::test {

class SocketClient {
public:
    /// Connects to `path`; on failure `error()` holds the errno (ENOENT, ECONNREFUSED, EACCES ...).
    explicit SocketClient(const std::string& path, int receive_buffer = 0);
    ~SocketClient();
    SocketClient(const SocketClient&) = delete;
    SocketClient& operator=(const SocketClient&) = delete;

    [[nodiscard]] bool connected() const noexcept { return fd_ >= 0; }
    [[nodiscard]] std::error_code error() const noexcept { return error_; }

    bool send(const std::string& line);  ///< adds '\n' if missing
    /// The next complete line (without '\n'), or nullopt at the deadline or end of stream.
    std::optional<std::string> read_line(std::chrono::milliseconds timeout);
    /// Reads lines until one whose "class" is `cls` (others are kept in skipped()).
    std::optional<std::string> read_class(const std::string& cls,
                                          std::chrono::milliseconds timeout);
    [[nodiscard]] bool closed_by_peer() const noexcept { return eof_; }
    /// The socket itself, for tests that shut down one direction.
    [[nodiscard]] int fd() const noexcept { return fd_; }
    void close();

private:
    int fd_ = -1;
    std::error_code error_;
    std::string buffer_;
    bool eof_ = false;
};

/// The "class" of a JSON line ("" if it has none or is not JSON).
std::string json_class(const std::string& line);

}  // namespace zstar::test
