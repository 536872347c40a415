// POSIX implementation of the client connection.
#include "connection.hpp"

#include <array>
#include <cerrno>
#include <cstring>
#include <system_error>
#include <utility>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

namespace zstar::ctl {

namespace {

/// A line longer than this is not a protocol line (a STROKE with a 10 s path is ~100 KB).
constexpr std::size_t kMaxLineBytes = 16U * 1024U * 1024U;

}  // namespace

std::string connect_error_message(const std::string& path, int err) {
    switch (err) {
        case ENOENT:
            return "zstard is not running (no socket at " + path +
                   "); start it with `zstard` or `systemctl start zstard`";
        case ECONNREFUSED:
            // The file exists but nobody listens: a daemon that died without cleaning up.
            return "zstard is not running (nothing listens on " + path +
                   "); start it with `zstard` or `systemctl start zstard`";
        case EACCES:
        case EPERM:
            return "permission denied on " + path + ": add yourself to the zstar group";
        case ENAMETOOLONG:
            return "socket path too long (at most 107 bytes): " + path;
        case ENOTSOCK:
            return path + " is not a socket: is --socket right?";
        default:
            return "cannot connect to " + path + ": " + std::generic_category().message(err);
    }
}

Connection::Connection(const std::string& path) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path.empty() || path.size() >= sizeof(addr.sun_path)) {
        throw ConnectError(path, path.empty() ? ENOENT : ENAMETOOLONG);
    }
    std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) {
        throw ConnectError(path, errno);
    }
    int rc = 0;
    do {
        // sockaddr_un -> sockaddr is the socket API's own cast.
        rc = ::connect(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
    } while (rc != 0 && errno == EINTR);
    if (rc != 0) {
        const int err = errno;
        ::close(fd_);
        fd_ = -1;
        throw ConnectError(path, err);
    }
}

Connection::~Connection() {
    if (fd_ >= 0) {
        ::close(fd_);
    }
}

Connection::Connection(Connection&& other) noexcept
    : fd_(std::exchange(other.fd_, -1))
    , buffer_(std::move(other.buffer_))
    , head_(std::exchange(other.head_, 0))
    , closed_(other.closed_) {}

Connection& Connection::operator=(Connection&& other) noexcept {
    if (this != &other) {
        if (fd_ >= 0) {
            ::close(fd_);
        }
        fd_ = std::exchange(other.fd_, -1);
        buffer_ = std::move(other.buffer_);
        head_ = std::exchange(other.head_, 0);
        closed_ = other.closed_;
    }
    return *this;
}

void Connection::send(std::string_view text) {
    while (!text.empty()) {
        // MSG_NOSIGNAL: a vanished daemon is an error here, not a SIGPIPE that kills us.
        const ssize_t n = ::send(fd_, text.data(), text.size(), MSG_NOSIGNAL);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            throw std::runtime_error(std::string("cannot send to zstard: ") + std::strerror(errno));
        }
        text.remove_prefix(static_cast<std::size_t>(n));
    }
}

bool Connection::take_line(std::string& line) {
    const std::size_t nl = buffer_.find('\n', head_);
    if (nl == std::string::npos) {
        return false;
    }
    std::size_t end = nl;
    if (end > head_ && buffer_[end - 1] == '\r') {
        --end;
    }
    line.assign(buffer_, head_, end - head_);
    head_ = nl + 1;
    if (head_ == buffer_.size()) {
        buffer_.clear();
        head_ = 0;
    }
    return true;
}

Connection::Read Connection::read_line(std::string& line, std::chrono::milliseconds timeout) {
    if (take_line(line)) {
        return Read::Line;
    }
    if (closed_ || fd_ < 0) {
        return Read::Closed;
    }
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (true) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
            deadline - std::chrono::steady_clock::now());
        pollfd pfd{fd_, POLLIN, 0};
        const int rc = ::poll(&pfd, 1, left.count() > 0 ? static_cast<int>(left.count()) : 0);
        if (rc < 0) {
            // EINTR: SIGINT arrived; the caller checks its stop flag.
            return errno == EINTR ? Read::Timeout : Read::Closed;
        }
        if (rc == 0) {
            return Read::Timeout;
        }
        if (head_ > 0) {  // compact before growing
            buffer_.erase(0, head_);
            head_ = 0;
        }
        std::array<char, 65536> chunk{};
        const ssize_t n = ::read(fd_, chunk.data(), chunk.size());
        if (n < 0 && errno == EINTR) {
            return Read::Timeout;
        }
        if (n <= 0) {
            closed_ = true;
            return Read::Closed;
        }
        buffer_.append(chunk.data(), static_cast<std::size_t>(n));
        if (take_line(line)) {
            return Read::Line;
        }
        if (buffer_.size() > kMaxLineBytes) {
            closed_ = true;  // not our protocol
            return Read::Closed;
        }
    }
}

}  // namespace zstar::ctl
