// The fake daemon's accept/serve loop (poll() with a 1 ms timeout doubles as the tick).
#include "fake_daemon.hpp"

#include <array>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <utility>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

namespace zstar::test {

FakeDaemon::FakeDaemon(std::string socket_path, OnRequest on_request, OnTick on_tick)
    : path_(std::move(socket_path))
    , on_request_(std::move(on_request))
    , on_tick_(std::move(on_tick)) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path_.size() >= sizeof(addr.sun_path)) {
        throw std::runtime_error("FakeDaemon: socket path too long: " + path_);
    }
    std::memcpy(addr.sun_path, path_.c_str(), path_.size() + 1);
    listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (listen_fd_ < 0 ||
        ::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)) != 0 ||
        ::listen(listen_fd_, 4) != 0) {
        throw std::runtime_error(std::string("FakeDaemon: cannot listen on ") + path_ + ": " +
                                 std::strerror(errno));
    }
    thread_ = std::thread([this] { run(); });
}

FakeDaemon::~FakeDaemon() {
    stop_ = true;
    thread_.join();
    ::close(listen_fd_);
    ::unlink(path_.c_str());
}

std::vector<std::string> FakeDaemon::requests() const {
    const std::lock_guard lock(mutex_);
    return requests_;
}

void FakeDaemon::run() {
    int client = -1;
    while (!stop_ && client < 0) {
        pollfd pfd{listen_fd_, POLLIN, 0};
        if (::poll(&pfd, 1, 5) > 0) {
            client = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
        }
    }
    if (client < 0) {
        return;
    }
    bool open = true;
    std::string out;
    const Send send = [&out](const std::string& line) {
        out += line + "\n";
    };
    auto flush = [&] {
        std::size_t done = 0;
        while (open && done < out.size()) {
            const ssize_t n = ::send(client, out.data() + done, out.size() - done, MSG_NOSIGNAL);
            if (n < 0) {
                open = errno == EINTR;
                continue;
            }
            done += static_cast<std::size_t>(n);
        }
        out.clear();
    };
    send(R"({"class":"VERSION","release":"0.1.0-fake","proto_major":1,"proto_minor":0})");
    flush();
    std::string in;
    auto next_tick = std::chrono::steady_clock::now();
    while (!stop_ && open) {
        pollfd pfd{client, POLLIN, 0};
        if (::poll(&pfd, 1, 1) > 0) {
            std::array<char, 4096> buf{};
            const ssize_t n = ::read(client, buf.data(), buf.size());
            if (n <= 0) {
                break;  // the client left
            }
            in.append(buf.data(), static_cast<std::size_t>(n));
            std::size_t nl = 0;
            while ((nl = in.find('\n')) != std::string::npos) {
                const std::string request = in.substr(0, nl);
                in.erase(0, nl + 1);
                {
                    const std::lock_guard lock(mutex_);
                    requests_.push_back(request);
                }
                if (on_request_) {
                    on_request_(request, send);
                }
            }
        }
        // One tick per elapsed millisecond, so the stream keeps its rate when poll() returns
        // early for a request.
        const auto now = std::chrono::steady_clock::now();
        while (on_tick_ && next_tick <= now && open) {
            if (!on_tick_(send)) {
                flush();
                open = false;
                break;
            }
            next_tick += std::chrono::milliseconds(1);
        }
        if (!on_tick_) {
            next_tick = now;
        }
        flush();
    }
    ::close(client);
}

}  // namespace zstar::test
