// A tiny stand-in for zstard in the zstarctl tests: a real AF_UNIX listening socket that serves
// one client on its own thread: a VERSION line, answers to requests, and a 1 kHz tick for
// streaming samples.
#pragma once

#include <atomic>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace zstar::test {

class FakeDaemon {
public:
    /// Queues `line` ('\n' added) to the client. Valid inside the callbacks only.
    using Send = std::function<void(const std::string& line)>;
    /// Called for every request line the client sends (without '\n').
    using OnRequest = std::function<void(const std::string& request, const Send& send)>;
    /// Called about every millisecond while a client is connected; returning false closes the
    /// client connection (the daemon "going away").
    using OnTick = std::function<bool(const Send& send)>;

    /// Binds and listens on `socket_path` and starts the thread. Throws std::runtime_error.
    FakeDaemon(std::string socket_path, OnRequest on_request, OnTick on_tick = {});
    ~FakeDaemon();
    FakeDaemon(const FakeDaemon&) = delete;
    FakeDaemon& operator=(const FakeDaemon&) = delete;

    /// Every request line received so far.
    [[nodiscard]] std::vector<std::string> requests() const;

private:
    void run();

    std::string path_;
    OnRequest on_request_;
    OnTick on_tick_;
    int listen_fd_ = -1;
    mutable std::mutex mutex_;
    std::vector<std::string> requests_;
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

}  // namespace zstar::test
