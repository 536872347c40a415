// Client server: Unix stream socket, one session per client, bounded queues, fan-out.
//
// Everything runs on one executor (single thread), so there are no locks. Handlers outlive
// neither their session (they hold a shared_ptr to it) nor the server (sessions hold a raw
// pointer to the server that ~Impl clears; server-level handlers check a weak token).
//
// SIGPIPE: sessions send with sendmsg(..., MSG_NOSIGNAL), and so does Asio for the refusal line
// (boost/asio/detail/impl/socket_ops.ipp, socket_ops::send), so writing to a client that has
// gone away gives EPIPE, never the signal, even if the process does not ignore SIGPIPE.
#include "client_server.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <utility>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <spdlog/sinks/null_sink.h>

#include "zstar/proto/codec.hpp"
#include "zstar/proto/requests.hpp"

#include "client_writer.hpp"
#include "log_limiter.hpp"
#include "outbound_queue.hpp"
#include "token_bucket.hpp"
#include "watch_policy.hpp"

namespace zstar::daemon {
namespace {

namespace asio = boost::asio;
using Protocol = asio::local::stream_protocol;
using Clock = std::chrono::steady_clock;

/// How long a closing client gets to take its last lines (farewell, final ERROR).
constexpr std::chrono::milliseconds kFlushTimeout{250};
/// Pause before accepting again after an accept error (EMFILE...), so it does not spin.
constexpr std::chrono::milliseconds kAcceptRetry{100};
/// A client still inside one overlong request line after this many bytes is disconnected
/// (the line itself was answered with ERROR once, at the 4 KiB cap).
constexpr std::uint64_t kMaxOverlongBytes = 64 * 1024;
/// ?STATUS={"clients":true}; costs one request more per this many clients connected: its work
/// and size grow with them, its cost to the asking client's budget grows alike.
constexpr std::size_t kClientsPerRequestToken = 16;
/// ?STROKES; (1.4) costs one request more per this many bytes of history it sends. Its lines
/// are shared (the history holds them anyway: a client costs a pointer per line, no copy), so
/// memory is not what it spends; writing is: each byte is written to this client on demand,
/// some 5-10 KB per stroke with its path. At one request, a burst of 20 requests for a history of
/// 32 such strokes would have the daemon write several MB for one client at once, and a few MB
/// a second after that. Charged by the bytes, the budget bounds what any request can make the
/// daemon write on demand alike: about this much per request (32 KiB, the size of a client's
/// own replies' bound), 320 KiB/s at the default rate; a history too large for a whole burst
/// costs a whole burst (TokenBucket), so it is never refused for good.
constexpr std::size_t kHistoryBytesPerToken = 32 * 1024;
/// Requests one client gets answered before the others (and the device) have their turn.
constexpr unsigned kRequestsPerTurn = 4;
/// A STATUS listing every client is encoded once for all who ask within this time.
constexpr std::chrono::milliseconds kFullStatusMaxAge{100};
/// Memory is given back after a burst of disconnects: once the clients have fallen to half
/// their peak, and by at least kTrimAfterDisconnects, or once this many bytes of queued replies
/// were freed; kTrimDelay after that (one malloc_trim per burst, not one per client, and none
/// for the steady coming and going of clients, whose memory is reused anyway).
constexpr std::chrono::seconds kTrimDelay{1};
constexpr std::size_t kTrimAfterDisconnects = 16;
constexpr std::size_t kTrimAfterReplyBytes = 256 * 1024;

}  // namespace

std::shared_ptr<const std::string> encode_shared(const proto::Message& m) {
    return std::make_shared<const std::string>(proto::encode(m));
}

struct ClientServer::Impl {
    class Session;
    class SessionWalk;

    Impl(asio::any_io_executor ex,
         ClientServerOptions opts,
         RequestHandler& h,
         std::shared_ptr<spdlog::logger> log)
        : executor(std::move(ex))
        , options(std::move(opts))
        , handler(h)
        , logger(log ? std::move(log)
                     : std::make_shared<spdlog::logger>(
                           "proto-server", std::make_shared<spdlog::sinks::null_sink_mt>()))
        , acceptor(executor)
        , accept_timer(executor)
        , path(options.socket_path) {}

    ~Impl();

    void bind_socket();
    void accept();
    void on_accept(const boost::system::error_code& ec, Protocol::socket socket);
    void refuse(Protocol::socket socket);
    void publish(const OutboundMessage& m) noexcept;
    void schedule_flush(std::shared_ptr<Session> session);
    void flush() noexcept;
    void reap() noexcept;
    void note_disconnect(std::size_t reply_bytes);
    void trim_memory();
    void unlink_socket() noexcept;
    [[nodiscard]] std::size_t live_clients() const noexcept;
    [[nodiscard]] std::vector<proto::ClientStatus> client_status() const;
    [[nodiscard]] std::uint64_t queued_bytes() const noexcept;
    [[nodiscard]] proto::Status status();
    [[nodiscard]] std::shared_ptr<const std::string> full_status();

    asio::any_io_executor executor;
    ClientServerOptions options;
    RequestHandler& handler;
    std::shared_ptr<spdlog::logger> logger;
    Protocol::acceptor acceptor;
    asio::steady_timer accept_timer;
    std::string path;
    bool bound_here = false;  ///< we created the socket file (unlinked on stop)
    bool stopped = false;
    bool iterating_sessions = false;  ///< a SessionWalk is on: sessions are not reaped meanwhile
    std::uint64_t next_id = 1;
    std::vector<std::shared_ptr<Session>> sessions;
    /// Sessions with lines queued since the last flush; one posted flush writes them all.
    std::vector<std::shared_ptr<Session>> to_flush;
    std::vector<std::shared_ptr<Session>> flushing;  ///< to_flush being written (keeps capacity)
    bool flush_posted = false;
    ClientServerStats stats;
    LogLimiter refuse_log{std::chrono::seconds(1)};
    LogLimiter accept_log{std::chrono::seconds(1)};
    LogLimiter fault_log{std::chrono::seconds(1)};
    LogLimiter overflow_log{std::chrono::seconds(1)};
    LogLimiter rate_log{std::chrono::seconds(1)};
    asio::steady_timer trim_timer{executor};
    bool trim_pending = false;
    std::size_t peak_clients = 0;  ///< most clients connected since the last trim
    std::size_t reply_bytes_since_trim = 0;
    /// The last STATUS with every client, shared by all who ask within kFullStatusMaxAge: one
    /// encoding and one copy in memory, however many clients ask at once.
    std::shared_ptr<const std::string> full_status_line;
    Clock::time_point full_status_at{};
    /// Server-level handlers hold a weak_ptr to this and do nothing once it has expired.
    std::shared_ptr<int> life = std::make_shared<int>(0);
};

/// The server calls into a list of its sessions (publish, flush, stop). A session can close
/// from inside such a call (a bound passed, a write failed), and close_now() reaps: it would
/// erase sessions from under the loop. While a walk is on, closing only marks the session
/// closed; the walk reaps once it is over. The one place `iterating_sessions` is set.
class ClientServer::Impl::SessionWalk {
public:
    explicit SessionWalk(Impl& server) noexcept
        : server_(server)
        , outer_(std::exchange(server.iterating_sessions, true)) {}
    ~SessionWalk() {
        server_.iterating_sessions = outer_;
        if (!outer_) {
            server_.reap();
        }
    }
    SessionWalk(const SessionWalk&) = delete;
    SessionWalk& operator=(const SessionWalk&) = delete;
    SessionWalk(SessionWalk&&) = delete;
    SessionWalk& operator=(SessionWalk&&) = delete;

private:
    Impl& server_;
    bool outer_;  ///< inside another walk, which reaps
};

/// One client connection: its lifecycle (the read loop, request handling and the request
/// budget, the ways and reasons it closes), its counters, and its queue bounds. What it takes of
/// the published messages is its WatchPolicy's answer; how its lines reach the socket, its
/// ClientWriter's business.
class ClientServer::Impl::Session : public std::enable_shared_from_this<Session>,
                                    private ClientWriter::Owner {
public:
    Session(Impl& server, Protocol::socket socket, std::uint64_t id)
        : server_(&server)
        , socket_(std::move(socket))
        , writer_(socket_, *this)
        , timer_(server.executor)
        , id_(id)
        , requests_(server.options.max_requests_per_s, server.options.request_burst) {}

    void start() {
        boost::system::error_code ec;
        if (server_->options.send_buffer_bytes > 0) {
            socket_.set_option(
                asio::socket_base::send_buffer_size(server_->options.send_buffer_bytes), ec);
        }
        enqueue_reply(proto::Message{server_->handler.version()});
        if (server_->options.idle_timeout.count() > 0) {
            timer_.expires_after(server_->options.idle_timeout);
            timer_.async_wait([self = shared_from_this()](const boost::system::error_code& e) {
                if (!e && self->server_ != nullptr && !self->closed_ && !self->watched_) {
                    self->server_->logger->debug("client {}: idle timeout (no WATCH)", self->id_);
                    self->close_now();
                }
            });
        }
        read();
    }

    /// Fan-out entry: queues `m` if the client's WATCH policy takes it and, for SAMPLE and
    /// POSITION, its queue is below the soft bound (else the message is dropped and counted).
    void offer(const OutboundMessage& m) {
        if (closed_ || closing_) {
            return;
        }
        switch (watch_.decide(m)) {
            case WatchPolicy::Verdict::Ignore:
                return;
            case WatchPolicy::Verdict::Skip:
                ++skipped_;
                return;
            case WatchPolicy::Verdict::Take:
                break;
        }
        if (is_lossy(m.kind)) {
            const OutboundQueue& queue = writer_.queue();
            if (queue.bytes() >= server_->options.soft_queue_bytes ||
                queue.size() >= server_->options.max_queue_messages) {
                ++dropped_;  // the oldest queued data stays: lines are never cut or reordered
                return;
            }
            watch_.taken(m);
        }
        if (const auto& line = watch_.line(m); line) {
            enqueue(line);
        }
    }

    /// Queues a whole line, or disconnects if it would take the queue past a hard bound: bytes
    /// or messages for any line, and for a reply (made for this client alone) the reply bounds.
    void enqueue(const std::shared_ptr<const std::string>& line, bool reply = false) {
        if (closed_ || line->empty()) {
            return;  // an empty line would give the writer a send of 0 bytes that never ends
        }
        const ClientServerOptions& o = server_->options;
        const OutboundQueue& queue = writer_.queue();
        const auto bound_passed = [&]() -> const char* {
            if (queue.bytes() + line->size() > o.max_queue_bytes ||
                queue.size() >= o.max_queue_messages) {
                return "overflow";
            }
            // The only reply queued may be longer than the bound (a STATUS listing every
            // client): one reply per client is still a bound per client.
            if (reply && queue.replies() > 0 &&
                (queue.reply_bytes() + line->size() > o.max_reply_bytes ||
                 queue.replies() >= o.max_replies)) {
                return "replies";
            }
            return nullptr;
        };
        const char* reason = bound_passed();
        if (reason != nullptr) {
            // What the socket takes at once is not held here: write before judging (the
            // writer writes nothing while it waits for a full socket). Otherwise the answers
            // to one read's worth of requests, all queued before the posted flush, would
            // disconnect a client that reads them as fast as they come.
            writer_.write_now();
            if (closed_) {
                return;
            }
            reason = bound_passed();
        }
        if (reason != nullptr) {
            overflow(reason, line->size());
            return;
        }
        writer_.push(line, reply);
        ++sent_;
        // Written once the current handler is done, so that everything it publishes (the
        // samples of all the frames one device read carried) leaves in one sendmsg.
        writer_.flush_soon();
    }

    /// The server's flush: writes what was queued since the writer asked for it.
    void flush() { writer_.flush(); }

    /// Queues the farewell line and closes once it is written (or after kFlushTimeout).
    void farewell(const std::shared_ptr<const std::string>& line) {
        if (closed_) {
            return;
        }
        if (line && !line->empty() &&
            writer_.queue().bytes() + line->size() <= server_->options.max_queue_bytes) {
            writer_.push(line);
            writer_.write_now();
        }
        close_after_flush();
    }

    /// Closes at once: socket, timer; the session leaves the server on the next reap.
    void close_now() {
        if (closed_) {
            return;
        }
        closed_ = true;
        boost::system::error_code ec;
        socket_.shutdown(Protocol::socket::shutdown_both, ec);
        socket_.close(ec);  // the writer stops with the socket
        timer_.cancel();
        const std::size_t reply_bytes = writer_.queue().reply_bytes();
        writer_.clear();
        if (server_ != nullptr) {
            server_->logger->debug(
                "client {} closed ({} sent, {} dropped, {} bad requests, {} over the request rate)",
                id_,
                sent_,
                dropped_,
                bad_requests_,
                requests_limited_);
            server_->note_disconnect(reply_bytes);
            if (!server_->iterating_sessions) {
                server_->reap();
            }
        }
    }

    void detach() noexcept {
        server_ = nullptr;
        closed_ = true;
        boost::system::error_code ec;
        socket_.close(ec);
        timer_.cancel();
    }

    [[nodiscard]] bool closed() const noexcept { return closed_; }
    [[nodiscard]] proto::ClientStatus status() const {
        return {id_, sent_, dropped_, skipped_, writer_.queue().bytes()};
    }

private:
    // ClientWriter::Owner. The writer calls these only while the socket is open, so server_ is
    // set (detach() closes the socket).
    void flush_later() override { server_->schedule_flush(shared_from_this()); }
    void on_written() override {
        if (closing_) {
            finish_close();
        }
    }
    void on_write_failed(std::string_view reason) override {
        server_->logger->debug("client {}: write: {}", id_, reason);
        close_now();
    }
    std::shared_ptr<void> keep_alive() override { return shared_from_this(); }

    /// Disconnects for a queue bound; `reason` is "overflow" (the whole queue) or "replies"
    /// (its own replies). Rate-limited: a flood of hostile clients can hit the bounds together.
    void overflow(const char* reason, std::size_t line_bytes) {
        Impl& s = *server_;
        ++s.stats.disconnected_overflow;
        std::uint64_t suppressed = 0;
        if (s.overflow_log.allow(suppressed)) {
            const ClientServerOptions& o = s.options;
            const OutboundQueue& queue = writer_.queue();
            s.logger->warn(
                "client {} disconnected: {} ({} bytes in {} lines queued, {} bytes in {} of them "
                "replies; a {} byte line would pass a bound: {} bytes / {} lines, replies {} "
                "bytes / {}; {} lines dropped before){}",
                id_,
                reason,
                queue.bytes(),
                queue.size(),
                queue.reply_bytes(),
                queue.replies(),
                line_bytes,
                o.max_queue_bytes,
                o.max_queue_messages,
                o.max_reply_bytes,
                o.max_replies,
                dropped_,
                LogLimiter::suffix(suppressed));
        }
        close_now();
    }

    void close_after_flush() {
        if (closed_) {
            return;
        }
        closing_ = true;
        if (writer_.queue().empty()) {  // (a writer waiting for the socket has lines queued)
            finish_close();
            return;
        }
        timer_.expires_after(kFlushTimeout);
        timer_.async_wait([self = shared_from_this()](const boost::system::error_code& e) {
            if (!e) {
                self->close_now();
            }
        });
    }

    void finish_close() {
        boost::system::error_code ec;
        socket_.shutdown(Protocol::socket::shutdown_send, ec);
        close_now();
    }

    void read() {
        socket_.async_read_some(
            asio::buffer(rx_),
            [self = shared_from_this()](const boost::system::error_code& ec, std::size_t n) {
                self->on_read(ec, n);
            });
    }

    void on_read(const boost::system::error_code& ec, std::size_t n) {
        if (closed_ || server_ == nullptr) {
            return;
        }
        if (ec) {
            // EOF: the client may have half-closed after its last request (socat, nc -N). One
            // that is watching keeps being served, as gpsd does, until a write fails; others get
            // their replies, then the connection closes.
            if (ec == asio::error::eof && watch_.enabled()) {
                server_->logger->debug("client {}: half-closed, still watching", id_);
                return;  // no more reads; writes go on
            }
            if (ec != asio::error::eof) {
                server_->logger->debug("client {}: read: {}", id_, ec.message());
            }
            close_after_flush();
            return;
        }
        decoder_.feed(std::span<const char>(rx_.data(), n));
        process();
    }

    /// Answers the requests received, at most kRequestsPerTurn of them before letting the loop
    /// run (the device, the other clients): a crowd flooding at once then delays the device by
    /// a few requests each, not by every burst of all of them. Reads again once all are done, so
    /// the socket holds the rest meanwhile.
    void process() {
        unsigned answered = 0;
        while (!closed_ && !closing_) {
            if (answered == kRequestsPerTurn) {
                asio::post(server_->executor, [self = shared_from_this()] {
                    if (self->server_ != nullptr && !self->closed_) {
                        self->process();
                    }
                });
                return;
            }
            auto item = decoder_.next();
            if (!item) {
                break;
            }
            if (item->status == proto::LineDecoder::Status::Overlong) {
                bad_request("request longer than " + std::to_string(proto::kMaxRequestBytes) +
                            " bytes");
                continue;
            }
            if (item->line.find_first_not_of(" \t\r") == std::string::npos) {
                continue;  // blank lines are ignored
            }
            try {
                // Over the limit, a line is not even parsed: ignoring must cost less than
                // answering.
                if (!requests_.has(1.0)) {
                    rate_limited();
                    continue;
                }
                const proto::Request request = proto::parse_request(item->line);
                // What ?STROKES sends decides what it costs: its lines are picked first (shared
                // pointers: nothing is copied), and dropped if it is over the limit.
                StrokeHistoryReply history;
                if (const auto* sr = std::get_if<proto::StrokesRequest>(&request)) {
                    history = server_->handler.strokes(*sr);
                }
                if (!requests_.take(cost(request, history))) {
                    rate_limited();
                    continue;
                }
                limited_ = false;
                ++answered;
                handle(request, history);
            } catch (const std::exception& e) {
                // A failing RequestHandler must not unwind io_context::run().
                server_->logger->error("client {}: request failed: {}", id_, e.what());
                enqueue_reply(proto::Message{proto::Error{"internal error"}});
            }
        }
        if (!closed_ && !closing_ && decoder_.skipping() > kMaxOverlongBytes) {
            ++server_->stats.disconnected_bad;
            server_->logger->info(
                "client {} disconnected: request line over {} bytes", id_, kMaxOverlongBytes);
            enqueue_reply(proto::Message{proto::Error{"request too long, closing"}});
            close_after_flush();
        }
        if (!closed_ && !closing_) {
            read();
        }
    }

    void handle(const proto::Request& request, const StrokeHistoryReply& history) {
        Impl& s = *server_;
        if (const auto* w = std::get_if<proto::WatchRequest>(&request)) {
            apply(*w);
            enqueue_reply(proto::Message{watch_.watch()});
        } else if (std::holds_alternative<proto::DevicesRequest>(request)) {
            enqueue_reply(proto::Message{s.handler.devices()});
        } else if (const auto* st = std::get_if<proto::StatusRequest>(&request)) {
            // Every client only when asked (paid for, see cost(), and shared): a reply whose
            // size grew with the clients made a flood of ?STATUS; cost memory and time
            // quadratic in them.
            if (st->clients) {
                enqueue(s.full_status(), /*reply=*/true);
            } else {
                proto::Status status = s.status();
                status.per_client = {this->status()};
                enqueue_reply(proto::Message{std::move(status)});
            }
        } else if (std::holds_alternative<proto::PollRequest>(request)) {
            enqueue_reply(proto::Message{s.handler.poll()});
        } else if (std::holds_alternative<proto::VersionRequest>(request)) {
            enqueue_reply(proto::Message{s.handler.version()});
        } else if (std::holds_alternative<proto::StrokesRequest>(request)) {
            send_history(history);
        } else {
            bad_request(std::get<proto::BadRequest>(request).reason);
        }
    }

    /// ?STROKES (1.4): the kept STROKE lines, then the STROKES summary. The lines are the
    /// history's own shared strings, queued as broadcast STROKE lines are: against the queue's
    /// bounds (bytes and lines), never dropped, and a client whose queue cannot take them is
    /// disconnected (overflow), as for any stroke. They are not replies: a pointer each is all
    /// they cost this client, so a history larger than the reply bound is delivered whole.
    void send_history(const StrokeHistoryReply& history) {
        for (const auto& line : history.lines) {
            if (closed_) {
                return;
            }
            if (line) {
                enqueue(line);
            }
        }
        enqueue_reply(proto::Message{
            proto::Strokes{static_cast<std::uint32_t>(history.lines.size()), history.limit}});
    }

    /// What a request takes from the client's budget (TokenBucket): 1, for the full STATUS one
    /// more per kClientsPerRequestToken clients, and for ?STROKES one more per
    /// kHistoryBytesPerToken bytes of `history`, so that the work and bytes a client can make
    /// the daemon spend per second stay bounded however many others are connected and however
    /// long the history is.
    [[nodiscard]] double cost(const proto::Request& request,
                              const StrokeHistoryReply& history) const {
        if (const auto* st = std::get_if<proto::StatusRequest>(&request); st && st->clients) {
            const std::size_t whole_tokens = server_->sessions.size() / kClientsPerRequestToken;
            return 1.0 + static_cast<double>(whole_tokens);
        }
        if (std::holds_alternative<proto::StrokesRequest>(request)) {
            std::size_t bytes = 0;
            for (const auto& line : history.lines) {
                bytes += line ? line->size() : 0;
            }
            const std::size_t whole_tokens = bytes / kHistoryBytesPerToken;
            return 1.0 + static_cast<double>(whole_tokens);
        }
        return 1.0;
    }

    /// A request over the rate limit: the first of a run is answered with ERROR (so the client
    /// knows why it gets no answer), the rest are ignored until the bucket has refilled.
    void rate_limited() {
        Impl& s = *server_;
        ++s.stats.requests_rate_limited;
        ++requests_limited_;
        if (limited_) {
            return;
        }
        limited_ = true;
        std::uint64_t suppressed = 0;
        if (s.rate_log.allow(suppressed)) {
            s.logger->info(
                "client {}: over {:g} requests/s (burst {:g}): answered with ERROR, ignoring "
                "requests until it slows down ({} so far){}",
                id_,
                s.options.max_requests_per_s,
                s.options.request_burst,
                requests_limited_,
                LogLimiter::suffix(suppressed));
        }
        enqueue_reply(proto::Message{proto::Error{
            fmt::format("too many requests (at most {:g} per second, bursts of {:g}): ignoring "
                        "requests until the rate is lower",
                        s.options.max_requests_per_s,
                        s.options.request_burst)}});
    }

    void apply(const proto::WatchRequest& w) {
        watch_.apply(w);
        if (watch_.enabled() && !watched_) {
            watched_ = true;
            timer_.cancel();  // the idle timeout no longer applies
        }
    }

    void bad_request(const std::string& reason) {
        Impl& s = *server_;
        ++s.stats.bad_requests;
        ++bad_requests_;
        if (bad_requests_ == 1) {
            std::uint64_t suppressed = 0;
            if (s.fault_log.allow(suppressed)) {
                s.logger->info("client {}: bad request: {} ({} similar messages suppressed)",
                               id_,
                               reason,
                               suppressed);
            }
        }
        enqueue_reply(proto::Message{proto::Error{reason}});
        if (bad_requests_ >= s.options.max_bad_requests) {
            ++s.stats.disconnected_bad;
            s.logger->info("client {} disconnected: {} bad requests", id_, bad_requests_);
            enqueue_reply(proto::Message{proto::Error{"too many bad requests, closing"}});
            close_after_flush();
        }
    }

    void enqueue_reply(const proto::Message& m) { enqueue(encode_shared(m), /*reply=*/true); }

    Impl* server_;
    Protocol::socket socket_;
    ClientWriter writer_;       ///< the queue, and writing it to socket_
    asio::steady_timer timer_;  ///< idle timeout, then the flush timeout when closing
    std::uint64_t id_;
    WatchPolicy watch_;
    bool watched_ = false;  ///< WATCH enable:true was seen once
    proto::LineDecoder decoder_{proto::kMaxRequestBytes};
    std::array<char, 4096> rx_{};
    bool closing_ = false;  ///< no more reads or messages; closes when the queue is written
    bool closed_ = false;
    std::uint64_t sent_ = 0;
    std::uint64_t dropped_ = 0;
    std::uint64_t skipped_ = 0;
    unsigned bad_requests_ = 0;
    TokenBucket requests_;  ///< the client's request budget
    bool limited_ = false;  ///< over it: the ERROR has been sent, requests are ignored
    std::uint64_t requests_limited_ = 0;
};

ClientServer::Impl::~Impl() {
    for (auto& s : sessions) {
        s->detach();
    }
    sessions.clear();
    boost::system::error_code ec;
    acceptor.close(ec);
    accept_timer.cancel();
    trim_timer.cancel();
    unlink_socket();
}

void ClientServer::Impl::unlink_socket() noexcept {
    if (bound_here) {
        bound_here = false;
        ::unlink(path.c_str());
    }
}

void ClientServer::Impl::bind_socket() {
    const auto fail = [this](int err, const char* what) {
        throw std::system_error(
            err, std::generic_category(), std::string(what) + " client socket " + path);
    };
    sockaddr_un addr{};
    if (path.empty() || path.size() >= sizeof(addr.sun_path)) {
        fail(ENAMETOOLONG, "cannot use");
    }
    struct stat st {};
    if (::lstat(path.c_str(), &st) == 0) {
        if (!S_ISSOCK(st.st_mode)) {
            fail(EEXIST, "refusing to replace (not a socket)");
        }
        // A socket that accepts connections belongs to a running daemon: leave it alone.
        const int probe = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (probe >= 0) {
            addr.sun_family = AF_UNIX;
            std::copy(path.begin(), path.end(), addr.sun_path);
            // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): the sockets API
            const int rc = ::connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr));
            ::close(probe);
            if (rc == 0) {
                fail(EADDRINUSE, "another server is listening on");
            }
        }
        if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
            fail(errno, "cannot remove stale");
        }
    }
    boost::system::error_code ec;
    acceptor.open(Protocol(), ec);
    if (!ec) {
        acceptor.bind(Protocol::endpoint(path), ec);
    }
    if (ec) {
        acceptor.close();
        fail(ec.value(), "cannot bind");
    }
    bound_here = true;
    if (::chmod(path.c_str(), options.socket_mode) != 0) {
        const int err = errno;
        acceptor.close(ec);
        unlink_socket();
        fail(err, "cannot chmod");
    }
    acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) {
        acceptor.close();
        unlink_socket();
        fail(ec.value(), "cannot listen on");
    }
}

void ClientServer::Impl::accept() {
    if (stopped) {
        return;
    }
    acceptor.async_accept([this, token = std::weak_ptr<int>(life)](
                              const boost::system::error_code& ec, Protocol::socket socket) {
        if (!token.expired()) {
            on_accept(ec, std::move(socket));
        }
    });
}

void ClientServer::Impl::on_accept(const boost::system::error_code& ec, Protocol::socket socket) {
    if (stopped || ec == asio::error::operation_aborted) {
        return;
    }
    if (ec) {
        // EMFILE/ENFILE/ENOBUFS: try again shortly instead of spinning on the error.
        std::uint64_t suppressed = 0;
        if (accept_log.allow(suppressed)) {
            logger->warn(
                "accept on {}: {} ({} similar errors suppressed)", path, ec.message(), suppressed);
        }
        accept_timer.expires_after(kAcceptRetry);
        accept_timer.async_wait(
            [this, token = std::weak_ptr<int>(life)](const boost::system::error_code& e) {
                if (!e && !token.expired()) {
                    accept();
                }
            });
        return;
    }
    if (live_clients() >= options.max_clients) {
        refuse(std::move(socket));
    } else {
        ++stats.accepted;
        const std::uint64_t id = next_id++;
        auto session = std::make_shared<Session>(*this, std::move(socket), id);
        sessions.push_back(session);
        peak_clients = std::max(peak_clients, live_clients());
        logger->debug("client {} connected ({} clients)", id, live_clients());
        session->start();
    }
    accept();
}

void ClientServer::Impl::refuse(Protocol::socket socket) {
    ++stats.refused;
    std::uint64_t suppressed = 0;
    if (refuse_log.allow(suppressed)) {
        logger->warn("client refused: {} clients connected (limit; {} more refusals suppressed)",
                     live_clients(),
                     suppressed);
    }
    static const auto kLine = encode_shared(proto::Message{proto::Error{"too many clients"}});
    // The line is far below any socket buffer, so one non-blocking send takes it whole.
    auto s = std::make_shared<Protocol::socket>(std::move(socket));
    asio::async_write(
        *s, asio::buffer(*kLine), [s, line = kLine](const boost::system::error_code&, std::size_t) {
            boost::system::error_code ec;
            s->shutdown(Protocol::socket::shutdown_both, ec);
            s->close(ec);
        });
}

void ClientServer::Impl::publish(const OutboundMessage& m) noexcept {
    if (stopped || !m.line) {
        return;
    }
    ++stats.messages_published;
    const SessionWalk walk(*this);
    try {
        for (auto& s : sessions) {
            s->offer(m);
        }
    } catch (const std::exception& e) {
        // Only std::bad_alloc can get here; the device path must not unwind.
        logger->error("publish: {}", e.what());
    }
}

void ClientServer::Impl::schedule_flush(std::shared_ptr<Session> session) {
    to_flush.push_back(std::move(session));
    if (flush_posted) {
        return;
    }
    flush_posted = true;
    asio::post(executor, [this, token = std::weak_ptr<int>(life)] {
        if (!token.expired()) {
            flush();
        }
    });
}

void ClientServer::Impl::flush() noexcept {
    flush_posted = false;
    flushing.swap(to_flush);
    const SessionWalk walk(*this);
    for (auto& session : flushing) {
        try {
            session->flush();
        } catch (const std::exception& e) {
            // Only a failing log sink could throw here; it must not unwind io_context::run(),
            // nor keep the other clients from their lines.
            logger->error("flush: {}", e.what());
        }
    }
    flushing.clear();
}

void ClientServer::Impl::reap() noexcept {
    std::erase_if(sessions, [](const auto& s) { return s->closed(); });
}

void ClientServer::Impl::note_disconnect(std::size_t reply_bytes) {
    reply_bytes_since_trim += reply_bytes;
    if (!options.trim_memory || trim_pending) {
        return;
    }
    const std::size_t live = live_clients();
    const bool shrunk = peak_clients >= live + kTrimAfterDisconnects && live <= peak_clients / 2;
    if (!shrunk && reply_bytes_since_trim < kTrimAfterReplyBytes) {
        return;
    }
    trim_pending = true;
    trim_timer.expires_after(kTrimDelay);
    trim_timer.async_wait(
        [this, token = std::weak_ptr<int>(life)](const boost::system::error_code& e) {
            if (!e && !token.expired()) {
                trim_memory();
            }
        });
}

void ClientServer::Impl::trim_memory() {
    trim_pending = false;
    const std::size_t live = live_clients();
    const std::size_t gone = peak_clients > live ? peak_clients - live : 0;
    peak_clients = live;
    const std::size_t bytes = std::exchange(reply_bytes_since_trim, 0);
    // The containers sized for the burst's peak keep their capacity otherwise.
    sessions.shrink_to_fit();
    to_flush.shrink_to_fit();
    flushing.shrink_to_fit();
#if defined(__GLIBC__)
    // glibc returns only the top of the heap by itself; what the burst's sessions and replies
    // used in between stays mapped until malloc_trim gives the free pages back.
    const auto start = Clock::now();
    ::malloc_trim(0);
    ++stats.memory_trims;
    logger->debug(
        "memory given back after {} fewer clients ({} bytes of queued replies freed) in {} us",
        gone,
        bytes,
        std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - start).count());
#else
    static_cast<void>(gone);
    static_cast<void>(bytes);
#endif
}

std::size_t ClientServer::Impl::live_clients() const noexcept {
    return static_cast<std::size_t>(std::count_if(
        sessions.begin(), sessions.end(), [](const auto& s) { return !s->closed(); }));
}

std::uint64_t ClientServer::Impl::queued_bytes() const noexcept {
    std::uint64_t total = 0;
    for (const auto& s : sessions) {
        if (!s->closed()) {
            total += s->status().queued_bytes;
        }
    }
    return total;
}

proto::Status ClientServer::Impl::status() {
    proto::Status s = handler.status();
    s.clients = live_clients();
    s.clients_dropped = stats.disconnected_overflow + stats.disconnected_bad;
    s.queued_bytes = queued_bytes();
    s.requests_limited = stats.requests_rate_limited;
    return s;
}

std::shared_ptr<const std::string> ClientServer::Impl::full_status() {
    const auto now = Clock::now();
    if (full_status_line && now - full_status_at < kFullStatusMaxAge) {
        return full_status_line;
    }
    proto::Status status = this->status();
    status.per_client = client_status();
    full_status_line = encode_shared(proto::Message{std::move(status)});
    full_status_at = now;
    return full_status_line;
}

std::vector<proto::ClientStatus> ClientServer::Impl::client_status() const {
    std::vector<proto::ClientStatus> out;
    out.reserve(sessions.size());
    for (const auto& s : sessions) {
        if (!s->closed()) {
            out.push_back(s->status());
        }
    }
    return out;
}

ClientServer::ClientServer(asio::any_io_executor executor,
                           ClientServerOptions options,
                           RequestHandler& handler,
                           std::shared_ptr<spdlog::logger> logger)
    : impl_(std::make_unique<Impl>(
          std::move(executor), std::move(options), handler, std::move(logger))) {
    const ClientServerOptions& o = impl_->options;
    if (o.max_queue_bytes < o.soft_queue_bytes) {
        throw std::invalid_argument("client server: max_queue_bytes is below soft_queue_bytes");
    }
    if (o.max_queue_messages == 0 || o.max_replies == 0 || !(o.max_requests_per_s > 0) ||
        !(o.request_burst >= 1)) {
        throw std::invalid_argument(
            "client server: queue and reply bounds and the request rate must be positive, the "
            "request burst at least 1");
    }
}

ClientServer::~ClientServer() = default;

void ClientServer::start() {
    Impl& s = *impl_;
    if (s.options.listen_fd >= 0) {
        boost::system::error_code ec;
        s.acceptor.assign(Protocol(), s.options.listen_fd, ec);
        if (ec) {
            throw std::system_error(
                ec.value(),
                std::generic_category(),
                "cannot adopt inherited client socket fd " + std::to_string(s.options.listen_fd));
        }
        // The inherited socket's own path, not the configured default (which is not used).
        const auto endpoint = s.acceptor.local_endpoint(ec);
        if (!ec && !endpoint.path().empty()) {
            s.path = endpoint.path();
        }
    } else {
        s.bind_socket();
    }
    s.stopped = false;
    s.logger->info("listening on {} (at most {} clients)", s.path, s.options.max_clients);
    s.accept();
}

void ClientServer::stop(const std::shared_ptr<const std::string>& farewell) {
    Impl& s = *impl_;
    if (s.stopped) {
        return;
    }
    s.stopped = true;
    boost::system::error_code ec;
    s.acceptor.close(ec);
    s.accept_timer.cancel();
    s.unlink_socket();
    const Impl::SessionWalk walk(s);
    for (auto& session : s.sessions) {
        session->farewell(farewell);
    }
}

void ClientServer::publish(const OutboundMessage& message) noexcept {
    impl_->publish(message);
}

std::size_t ClientServer::client_count() const noexcept {
    return impl_->live_clients();
}

std::vector<proto::ClientStatus> ClientServer::client_status() const {
    return impl_->client_status();
}

const ClientServerStats& ClientServer::stats() const noexcept {
    return impl_->stats;
}

const std::string& ClientServer::socket_path() const noexcept {
    return impl_->path;
}

}  // namespace zstar::daemon
