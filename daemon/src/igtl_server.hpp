// The OpenIGTLink side of the daemon: a TCP server on the service's own event loop (no library
// sockets, no threads), one session per navigation client with a bounded outbound queue.
// Messages are packed once by zstar::igtl and shared by every client they go to.
//
// Queue policy per client: tracking messages (TRANSFORM, TDATA) are "newest wins": a queued,
// unsent one of the same tool is replaced, and above soft_queue_bytes they are dropped
// (counted). STRING, STATUS and answers are never dropped: one that would take the queue past
// max_queue_bytes disconnects the client. A client that never reads therefore costs at most
// max_queue_bytes plus its kernel send buffer, and never delays anyone else.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include <spdlog/logger.h>

#include "zstar/driver/asio.hpp"
#include "zstar/igtl/messages.hpp"
#include "zstar/igtl/request_reader.hpp"
#include "zstar/sensors.hpp"

namespace zstar::daemon {

struct IgtlServerOptions {
    std::uint16_t port = 0;                  ///< 0: OpenIGTLink off (unless listen_fd is given)
    std::string bind_address = "127.0.0.1";  ///< anything else is an explicit choice (logged)
    int listen_fd = -1;  ///< an inherited listening TCP socket (socket activation, name "igtl")
    std::size_t max_clients = 128;  ///< more are closed at once (logged, rate-limited)
    std::size_t soft_queue_bytes = 64 * 1024;
    std::size_t max_queue_bytes = 1024 * 1024;
    /// Malformed messages (bad CRC, bad body, oversized request) before a disconnect.
    unsigned max_bad_messages = 16;
    /// Requests answered per second and client (a burst of this many is allowed); more are
    /// ignored and counted.
    double max_requests_per_s = 200;
    int send_buffer_bytes = 64 * 1024;  ///< SO_SNDBUF per client (bounds kernel memory)
    igtl::ReaderLimits reader;
    std::string status_device = "zstard";  ///< device name of STATUS, CAPABILITY, RTS_TDATA
    std::string tdata_device = "zstard";   ///< device name of TDATA messages
};

struct IgtlServerStats {
    std::uint64_t accepted = 0;
    std::uint64_t refused = 0;  ///< over max_clients
    std::uint64_t disconnected_overflow = 0;
    std::uint64_t disconnected_bad = 0;  ///< fatal input or too many bad messages
    std::uint64_t bad_messages = 0;
    std::uint64_t requests = 0;               ///< answered
    std::uint64_t requests_rate_limited = 0;  ///< over max_requests_per_s, ignored
    std::uint64_t unknown_messages = 0;       ///< read past
    std::uint64_t tracking_replaced = 0;      ///< queued TRANSFORM/TDATA replaced by a newer one
    std::uint64_t tracking_dropped = 0;       ///< over soft_queue_bytes
    std::uint64_t messages_queued = 0;
};

/// Single-threaded: every method runs on `executor` (or before io_context::run()).
class IgtlServer {
public:
    /// Tools are numbered 0..kMaxTools-1 (the daemon uses the sensor index).
    static constexpr std::size_t kMaxTools = kMaxSensors;

    IgtlServer(boost::asio::any_io_executor executor,
               IgtlServerOptions options,
               std::shared_ptr<spdlog::logger> logger = nullptr);
    ~IgtlServer();
    IgtlServer(const IgtlServer&) = delete;
    IgtlServer& operator=(const IgtlServer&) = delete;

    /// Binds and listens. Throws std::system_error naming address and port on failure.
    void start();
    /// Sends `farewell` (if given) to every client, then closes them and the listener.
    void stop(const igtl::Status* farewell = nullptr);

    /// A tool's new pose: TRANSFORM to every client, TDATA (all tools) to clients that asked
    /// for it with STT_TDATA, at their interval. Kept for GET_TRANS and for new clients.
    void publish_pose(unsigned tool,
                      const std::string& name,
                      const igtl::Pose& pose,
                      igtl::Timestamp ts) noexcept;
    /// A STRING to every client; never dropped.
    void publish_string(const std::string& name,
                        std::string_view text,
                        igtl::Timestamp ts) noexcept;
    /// A STATUS to every client (never dropped), kept for GET_STATUS and new clients.
    void publish_status(const igtl::Status& status, igtl::Timestamp ts) noexcept;

    [[nodiscard]] std::size_t client_count() const noexcept;
    [[nodiscard]] const IgtlServerStats& stats() const noexcept;
    /// The local port listened on (after start()).
    [[nodiscard]] std::uint16_t bound_port() const noexcept;
    /// True if start() will listen: a port is configured or a socket was inherited.
    [[nodiscard]] static bool enabled(const IgtlServerOptions& options) noexcept {
        return options.port != 0 || options.listen_fd >= 0;
    }

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace zstar::daemon
