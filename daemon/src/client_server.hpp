// The client side of the daemon: a Unix stream socket (bound here or inherited from systemd),
// one session per client with its own WATCH policy (watch_policy.hpp) and a bounded outbound
// queue written by its ClientWriter (client_writer.hpp), fan-out of messages serialised once.
// Nothing a client does can block the device path or other clients.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <sys/types.h>

#include <spdlog/logger.h>

#include "zstar/driver/asio.hpp"
#include "zstar/proto/messages.hpp"
#include "zstar/proto/requests.hpp"

#include "watch_policy.hpp"  // MessageKind, OutboundMessage

namespace zstar::daemon {

/// `m` serialised once (one JSON line), to be shared by every client it goes to.
[[nodiscard]] std::shared_ptr<const std::string> encode_shared(const proto::Message& m);

struct ClientServerOptions {
    std::string socket_path;        ///< bound (stale socket unlinked first) unless listen_fd >= 0
    int listen_fd = -1;             ///< an inherited listening socket (socket activation)
    mode_t socket_mode = 0660;      ///< for a socket bound here
    std::size_t max_clients = 256;  ///< more are refused with an ERROR line
    /// Per-client queue: SAMPLE/POSITION are dropped (counted) once this many bytes wait;
    /// any other message that would take the queue past max_queue_bytes or max_queue_messages
    /// disconnects the client (SAMPLE/POSITION are dropped there too).
    std::size_t soft_queue_bytes = 64 * 1024;
    std::size_t max_queue_bytes = 1024 * 1024;
    std::size_t max_queue_messages = 4096;
    /// Replies (answers to the client's own requests, its ERRORs and banner) are made for that
    /// client alone: every byte of them is memory it holds, where shared messages cost a pointer.
    /// A reply that would take its unsent replies past either bound disconnects it (reason
    /// `replies`, counted in clients_dropped), unless it is the only one (a ?STATUS listing
    /// every client may be longer than max_reply_bytes on its own).
    std::size_t max_reply_bytes = 32 * 1024;
    std::size_t max_replies = 32;
    /// Requests answered per second and client, after a burst of request_burst. The first
    /// request over the limit is answered with ERROR; more are ignored (counted) until the
    /// client is within the limit again. ?STATUS={"clients":true}; costs one request more per
    /// 16 clients connected, so that what it costs the daemon does not grow with them.
    double max_requests_per_s = 10;
    double request_burst = 20;
    /// After a burst of disconnects, give the freed heap back to the system (malloc_trim):
    /// glibc keeps it otherwise, and a daemon under MemoryMax would stay at its peak.
    bool trim_memory = true;
    unsigned max_bad_requests = 5;  ///< malformed/oversized/unknown requests before a disconnect
    std::chrono::seconds idle_timeout{0};  ///< close clients that never send WATCH (0: never)
    int send_buffer_bytes = 32 * 1024;     ///< SO_SNDBUF per client (bounds kernel memory)
};

/// The answer to ?STROKES (1.4): STROKE lines the daemon keeps anyway (shared, as broadcast
/// ones are: a pointer each per client), and the history's capacity.
struct StrokeHistoryReply {
    std::vector<std::shared_ptr<const std::string>> lines;  ///< oldest first, '\n' included
    std::uint32_t limit = 0;  ///< the most strokes kept (0: no history)
};

/// What the server asks the rest of the daemon to answer requests. Called on the executor.
class RequestHandler {
public:
    virtual ~RequestHandler() = default;
    virtual proto::Version version() = 0;
    virtual proto::Devices devices() = 0;
    /// Device-side counters; the server adds its own (clients, per-client drops).
    virtual proto::Status status() = 0;
    virtual proto::Poll poll() = 0;
    /// ?STROKES (1.4): the kept strokes `request` selects. The server queues the lines as
    /// shared messages (the client's queue bounds, not its reply bounds), then the STROKES
    /// summary as a reply. By default nothing is kept.
    virtual StrokeHistoryReply strokes(const proto::StrokesRequest& request) {
        static_cast<void>(request);
        return {};
    }
};

struct ClientServerStats {
    std::uint64_t accepted = 0;
    std::uint64_t refused = 0;                ///< over max_clients
    std::uint64_t disconnected_overflow = 0;  ///< a queue or reply bound (reasons in the log)
    std::uint64_t disconnected_bad = 0;       ///< too many bad requests
    std::uint64_t bad_requests = 0;
    std::uint64_t requests_rate_limited = 0;  ///< over max_requests_per_s: ERROR or ignored
    std::uint64_t messages_published = 0;
    std::uint64_t memory_trims = 0;  ///< malloc_trim calls after disconnects
};

/// Single-threaded: every method runs on `executor` (or before io_context::run()).
class ClientServer {
public:
    ClientServer(boost::asio::any_io_executor executor,
                 ClientServerOptions options,
                 RequestHandler& handler,
                 std::shared_ptr<spdlog::logger> logger = nullptr);
    ~ClientServer();
    ClientServer(const ClientServer&) = delete;
    ClientServer& operator=(const ClientServer&) = delete;

    /// Binds/listens (or adopts listen_fd) and starts accepting. Throws std::system_error naming
    /// the socket path on failure (setup).
    void start();
    /// Closes the listener and every client (after queuing `farewell`, if given).
    void stop(const std::shared_ptr<const std::string>& farewell = nullptr);

    /// Queues `message` for every client whose policy wants it. Never blocks, never throws.
    void publish(const OutboundMessage& message) noexcept;

    [[nodiscard]] std::size_t client_count() const noexcept;
    [[nodiscard]] std::vector<proto::ClientStatus> client_status() const;
    [[nodiscard]] const ClientServerStats& stats() const noexcept;
    [[nodiscard]] const std::string& socket_path() const noexcept;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace zstar::daemon
