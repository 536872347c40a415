// OpenIGTLink server: TCP acceptor, sessions, bounded "newest wins" queues, request answers.
//
// Everything runs on one executor (single thread), so there are no locks. Handlers hold a
// shared_ptr to their session; sessions hold a raw pointer to the server that ~Impl clears.
// Writes use sendmsg(MSG_NOSIGNAL) inside Asio, so a vanished client gives EPIPE, never SIGPIPE.
#include "igtl_server.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <optional>
#include <system_error>
#include <utility>
#include <vector>

#include <sys/socket.h>

#include <spdlog/sinks/null_sink.h>

#include "log_limiter.hpp"
#include "outbound_queue.hpp"

namespace zstar::daemon {
namespace {

namespace asio = boost::asio;
using Tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

constexpr std::chrono::milliseconds kFlushTimeout{250};
constexpr std::chrono::milliseconds kAcceptRetry{100};
/// Queue slots of replaceable messages: one TRANSFORM per tool, then one TDATA.
constexpr int kTdataSlot = static_cast<int>(IgtlServer::kMaxTools);
constexpr int kReliable = OutboundQueue::kReliable;

using Bytes = std::shared_ptr<const std::string>;

Bytes share(std::string s) {
    return std::make_shared<const std::string>(std::move(s));
}

igtl::Timestamp wall_now() {
    return igtl::to_timestamp(
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());
}

}  // namespace

struct IgtlServer::Impl {
    class Session;

    struct ToolState {
        bool known = false;
        std::string name;
        igtl::Pose pose;
        igtl::Timestamp ts;
        Bytes transform;  ///< the latest TRANSFORM, packed
    };

    Impl(asio::any_io_executor ex, IgtlServerOptions opts, std::shared_ptr<spdlog::logger> log)
        : executor(std::move(ex))
        , options(std::move(opts))
        , logger(log ? std::move(log)
                     : std::make_shared<spdlog::logger>(
                           "igtl", std::make_shared<spdlog::sinks::null_sink_mt>()))
        , acceptor(executor)
        , accept_timer(executor) {
        status = share(igtl::encode_status(
            options.status_device,
            igtl::Status{igtl::StatusCode::NotReady, "NOT_READY", "zstard starting"},
            wall_now()));
    }
    ~Impl();

    void accept();
    void on_accept(const boost::system::error_code& ec, Tcp::socket socket);
    void broadcast(const Bytes& message, int slot) noexcept;
    void reap() noexcept;
    void schedule_flush(std::shared_ptr<Session> session);
    void flush() noexcept;
    [[nodiscard]] Bytes tdata_now() const;

    asio::any_io_executor executor;
    IgtlServerOptions options;
    std::shared_ptr<spdlog::logger> logger;
    Tcp::acceptor acceptor;
    asio::steady_timer accept_timer;
    std::uint16_t port = 0;
    bool stopped = false;
    bool iterating = false;  ///< sessions must not be erased meanwhile
    std::uint64_t next_id = 1;
    std::vector<std::shared_ptr<Session>> sessions;
    /// Sessions with messages queued since the last flush; one posted flush writes them all.
    std::vector<std::shared_ptr<Session>> to_flush;
    std::vector<std::shared_ptr<Session>> flushing;  ///< to_flush being written (keeps capacity)
    bool flush_posted = false;
    std::array<ToolState, kMaxTools> tools{};
    Bytes status;
    IgtlServerStats stats;
    LogLimiter refuse_log;
    LogLimiter fault_log;
    std::shared_ptr<int> life = std::make_shared<int>(0);
};

class IgtlServer::Impl::Session : public std::enable_shared_from_this<Session>,
                                  private igtl::RequestVisitor {
public:
    Session(Impl& server, Tcp::socket socket, std::uint64_t id)
        : server_(&server)
        , socket_(std::move(socket))
        , timer_(server.executor)
        , reader_(server.options.reader)
        , id_(id)
        , tokens_(server.options.max_requests_per_s)
        , refilled_(Clock::now()) {
        boost::system::error_code ec;
        peer_ = socket_.remote_endpoint(ec).address().to_string(ec);
    }

    void start() {
        boost::system::error_code ec;
        socket_.set_option(Tcp::no_delay(true), ec);  // small messages, latency matters
        if (server_->options.send_buffer_bytes > 0) {
            socket_.set_option(
                asio::socket_base::send_buffer_size(server_->options.send_buffer_bytes), ec);
        }
        // A client that connects late sees the state and the held poses at once.
        enqueue(server_->status, kReliable);
        for (std::size_t i = 0; i < server_->tools.size(); ++i) {
            if (server_->tools[i].transform) {
                enqueue(server_->tools[i].transform, static_cast<int>(i));
            }
        }
        read();
    }

    /// Queues one message; slot >= 0 marks it replaceable (newest wins, droppable). Nothing is
    /// written here: one flush per loop turn sends everything a turn queued in one sendmsg.
    void enqueue(const Bytes& message, int slot) noexcept {
        if (closed_ || closing_ || server_ == nullptr) {
            return;
        }
        if (slot != kReliable) {
            // A client whose socket is full gets the newest pose, not a backlog. A client that
            // keeps up gets every message: its queue is written out each loop turn.
            if (blocked_ && queue_.replace_unsent(slot, message)) {
                ++server_->stats.tracking_replaced;
                return;
            }
            if (queue_.bytes() + message->size() > server_->options.soft_queue_bytes) {
                ++server_->stats.tracking_dropped;
                ++dropped_;
                return;
            }
        } else if (queue_.bytes() + message->size() > server_->options.max_queue_bytes) {
            ++server_->stats.disconnected_overflow;
            std::uint64_t suppressed = 0;
            if (server_->fault_log.allow(suppressed)) {
                server_->logger->warn(
                    "OpenIGTLink client {} ({}): queue over {} bytes, disconnecting ({} tracking "
                    "messages dropped before){}",
                    id_,
                    peer_,
                    server_->options.max_queue_bytes,
                    dropped_,
                    LogLimiter::suffix(suppressed));
            }
            close_now();
            return;
        }
        queue_.push(message, slot);
        ++server_->stats.messages_queued;
        if (!blocked_ && !write_scheduled_) {
            write_scheduled_ = true;
            server_->schedule_flush(shared_from_this());
        }
    }

    /// The server's flush: writes what was queued since the last one.
    void flush() {
        write_scheduled_ = false;
        write();
    }

    /// TDATA for a client that asked for it, no more often than its interval.
    [[nodiscard]] bool wants_tdata(Clock::time_point now) const noexcept {
        return tracking_ && (now - last_tdata_ >= tdata_interval_);
    }
    void sent_tdata(Clock::time_point now) noexcept { last_tdata_ = now; }

    /// Queues what is left, then closes when it is written (or after a short bound).
    void close_after_flush() {
        if (closed_ || closing_) {
            return;
        }
        closing_ = true;
        if (queue_.empty()) {
            close_now();
            return;
        }
        timer_.expires_after(kFlushTimeout);
        timer_.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
            if (!ec) {
                self->close_now();
            }
        });
    }

    void close_now() noexcept {
        if (closed_) {
            return;
        }
        closed_ = true;
        boost::system::error_code ec;
        socket_.shutdown(Tcp::socket::shutdown_both, ec);
        socket_.close(ec);
        timer_.cancel();
        queue_.clear();
        if (server_ != nullptr) {
            server_->logger->debug("OpenIGTLink client {} ({}) closed", id_, peer_);
            asio::post(server_->executor, [w = std::weak_ptr<int>(server_->life), s = server_] {
                if (!w.expired()) {
                    s->reap();
                }
            });
        }
    }

    void detach() noexcept { server_ = nullptr; }
    [[nodiscard]] bool closed() const noexcept { return closed_; }

private:
    void read() {
        socket_.async_read_some(
            asio::buffer(buffer_),
            [self = shared_from_this()](const boost::system::error_code& ec, std::size_t n) {
                if (self->closed_ || self->server_ == nullptr) {
                    return;
                }
                if (ec) {
                    self->close_now();  // EOF (a client closing) or a reset
                    return;
                }
                const std::uint64_t skipped = self->reader_.stats().skipped;
                self->reader_.feed(std::span<const std::uint8_t>(self->buffer_.data(), n), *self);
                if (self->server_ != nullptr) {  // types zstard does not answer, read past
                    self->server_->stats.unknown_messages +=
                        self->reader_.stats().skipped - skipped;
                }
                if (!self->closed_ && !self->closing_) {
                    self->read();
                }
            });
    }

    /// Sends the queue straight from the loop (OutboundQueue: one sendmsg for everything a
    /// loop turn queued). Only when the socket is full does it wait for POLLOUT; meanwhile the
    /// client counts as blocked and tracking messages replace each other.
    void write() {
        if (blocked_ || closed_) {
            return;
        }
        int err = 0;
        switch (queue_.send(socket_.native_handle(), err)) {
            case OutboundQueue::SendResult::WouldBlock:
                wait_writable();
                return;
            case OutboundQueue::SendResult::Failed:
                close_now();
                return;
            case OutboundQueue::SendResult::Drained:
                break;
        }
        if (closing_) {
            close_now();
        }
    }

    void wait_writable() {
        blocked_ = true;
        socket_.async_wait(Tcp::socket::wait_write,
                           [self = shared_from_this()](const boost::system::error_code& ec) {
                               self->blocked_ = false;
                               if (self->closed_ || self->server_ == nullptr) {
                                   return;
                               }
                               if (ec) {
                                   self->close_now();
                                   return;
                               }
                               self->write();
                           });
    }

    // igtl::RequestVisitor
    void on_request(const igtl::Request& request) override;
    void on_error(igtl::ReadError error, std::string_view detail) override;
    [[nodiscard]] bool take_token() noexcept;

    Impl* server_;
    Tcp::socket socket_;
    asio::steady_timer timer_;
    igtl::RequestReader reader_;
    std::uint64_t id_;
    std::string peer_;
    std::array<std::uint8_t, 4096> buffer_{};
    OutboundQueue queue_;
    bool blocked_ = false;  ///< the socket was full: waiting for POLLOUT
    bool write_scheduled_ = false;
    bool closing_ = false;
    bool closed_ = false;
    std::uint64_t dropped_ = 0;
    unsigned bad_ = 0;
    bool tracking_ = false;
    Clock::duration tdata_interval_{};
    Clock::time_point last_tdata_{};
    double tokens_;
    Clock::time_point refilled_;
};

// --- requests
// --------------------------------------------------------------------------------------

bool IgtlServer::Impl::Session::take_token() noexcept {
    const double rate = server_->options.max_requests_per_s;
    const auto now = Clock::now();
    tokens_ =
        std::min(rate, tokens_ + rate * std::chrono::duration<double>(now - refilled_).count());
    refilled_ = now;
    if (tokens_ < 1.0) {
        return false;
    }
    tokens_ -= 1.0;
    return true;
}

void IgtlServer::Impl::Session::on_request(const igtl::Request& request) {
    if (server_ == nullptr || closed_ || closing_) {
        return;
    }
    Impl& s = *server_;
    if (!take_token()) {
        ++s.stats.requests_rate_limited;
        std::uint64_t suppressed = 0;
        if (s.fault_log.allow(suppressed)) {
            s.logger->warn(
                "OpenIGTLink client {} ({}): more than {:g} requests/s, ignoring "
                "'{}'{}",
                id_,
                peer_,
                s.options.max_requests_per_s,
                request.type_name,
                LogLimiter::suffix(suppressed));
        }
        return;
    }
    ++s.stats.requests;
    const igtl::Timestamp now = wall_now();
    switch (request.type) {
        case igtl::RequestType::GetStatus:
            enqueue(s.status, kReliable);
            break;
        case igtl::RequestType::GetTransform: {
            bool found = false;
            for (const ToolState& tool : s.tools) {
                if (tool.transform &&
                    (request.device_name.empty() || request.device_name == tool.name)) {
                    enqueue(tool.transform, kReliable);  // asked for: never dropped
                    found = true;
                }
            }
            if (!found) {
                enqueue(
                    share(igtl::encode_status(
                        request.device_name.empty() ? s.options.status_device : request.device_name,
                        igtl::Status{igtl::StatusCode::NotFound,
                                     "NOT_FOUND",
                                     "no pose measured yet for this device"},
                        now)),
                    kReliable);
            }
            break;
        }
        case igtl::RequestType::GetCapability:
            enqueue(share(igtl::encode_capability(
                        s.options.status_device, igtl::server_capabilities(), now)),
                    kReliable);
            break;
        case igtl::RequestType::StartTracking:
            tracking_ = true;
            tdata_interval_ = std::chrono::milliseconds(std::max(0, request.resolution_ms));
            last_tdata_ = {};
            enqueue(share(igtl::encode_rts_tdata(s.options.tdata_device, true, now)), kReliable);
            if (const Bytes tdata = s.tdata_now()) {
                last_tdata_ = Clock::now();
                enqueue(tdata, kTdataSlot);
            }
            break;
        case igtl::RequestType::StopTracking:
            tracking_ = false;
            enqueue(share(igtl::encode_rts_tdata(s.options.tdata_device, true, now)), kReliable);
            break;
        case igtl::RequestType::Other:
            break;
    }
}

void IgtlServer::Impl::Session::on_error(igtl::ReadError error, std::string_view detail) {
    if (server_ == nullptr || closed_) {
        return;
    }
    Impl& s = *server_;
    ++s.stats.bad_messages;
    const bool fatal = igtl::is_fatal(error) || ++bad_ >= s.options.max_bad_messages;
    std::uint64_t suppressed = 0;
    if (s.fault_log.allow(suppressed)) {
        s.logger->warn("OpenIGTLink client {} ({}): {} ({}){}{}",
                       id_,
                       peer_,
                       igtl::to_string(error),
                       detail,
                       fatal ? "; disconnecting" : "; ignored",
                       LogLimiter::suffix(suppressed));
    }
    if (fatal) {
        ++s.stats.disconnected_bad;
        close_now();
    }
}

// --- server
// ----------------------------------------------------------------------------------------

IgtlServer::Impl::~Impl() {
    for (auto& session : sessions) {
        session->close_now();
        session->detach();
    }
}

void IgtlServer::Impl::accept() {
    if (stopped) {
        return;
    }
    acceptor.async_accept([this, w = std::weak_ptr<int>(life)](const boost::system::error_code& ec,
                                                               Tcp::socket socket) {
        if (w.expired()) {
            return;
        }
        on_accept(ec, std::move(socket));
    });
}

void IgtlServer::Impl::on_accept(const boost::system::error_code& ec, Tcp::socket socket) {
    if (stopped || ec == asio::error::operation_aborted) {
        return;
    }
    if (ec) {
        // EMFILE and friends: say so (rate-limited) and retry shortly instead of spinning.
        std::uint64_t suppressed = 0;
        if (fault_log.allow(suppressed)) {
            logger->warn("OpenIGTLink accept failed: {}", ec.message());
        }
        accept_timer.expires_after(kAcceptRetry);
        accept_timer.async_wait(
            [this, w = std::weak_ptr<int>(life)](const boost::system::error_code& e) {
                if (!e && !w.expired()) {
                    accept();
                }
            });
        return;
    }
    if (sessions.size() >= options.max_clients) {
        ++stats.refused;
        std::uint64_t suppressed = 0;
        if (refuse_log.allow(suppressed)) {
            boost::system::error_code e;
            logger->warn("OpenIGTLink: refusing a client from {}: {} connected (max_clients){}",
                         socket.remote_endpoint(e).address().to_string(e),
                         sessions.size(),
                         suppressed != 0 ? fmt::format(" [{} more refused]", suppressed) : "");
        }
        boost::system::error_code e;
        socket.close(e);
        accept();
        return;
    }
    ++stats.accepted;
    auto session = std::make_shared<Session>(*this, std::move(socket), next_id++);
    sessions.push_back(session);
    logger->debug("OpenIGTLink client {} connected ({} now)", next_id - 1, sessions.size());
    session->start();
    accept();
}

void IgtlServer::Impl::reap() noexcept {
    if (iterating) {
        return;  // the loop that is iterating reaps when it is done
    }
    std::erase_if(sessions, [](const std::shared_ptr<Session>& s) { return s->closed(); });
    if (sessions.empty()) {
        sessions.shrink_to_fit();
    }
}

void IgtlServer::Impl::broadcast(const Bytes& message, int slot) noexcept {
    iterating = true;
    for (std::size_t i = 0; i < sessions.size(); ++i) {
        sessions[i]->enqueue(message, slot);
    }
    iterating = false;
    reap();
}

void IgtlServer::Impl::schedule_flush(std::shared_ptr<Session> session) {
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

void IgtlServer::Impl::flush() noexcept {
    flush_posted = false;
    flushing.swap(to_flush);
    iterating = true;
    for (auto& session : flushing) {
        session->flush();
    }
    iterating = false;
    flushing.clear();
    reap();
}

Bytes IgtlServer::Impl::tdata_now() const {
    std::vector<igtl::Tool> list;
    igtl::Timestamp latest{};
    for (const ToolState& tool : tools) {
        if (tool.known) {
            list.push_back(igtl::Tool{tool.name, tool.pose});
            if (igtl::to_seconds(tool.ts) > igtl::to_seconds(latest)) {
                latest = tool.ts;
            }
        }
    }
    if (list.empty()) {
        return nullptr;
    }
    return share(igtl::encode_tdata(options.tdata_device, list, latest));
}

IgtlServer::IgtlServer(asio::any_io_executor executor,
                       IgtlServerOptions options,
                       std::shared_ptr<spdlog::logger> logger)
    : impl_(std::make_unique<Impl>(std::move(executor), std::move(options), std::move(logger))) {}

IgtlServer::~IgtlServer() = default;

void IgtlServer::start() {
    Impl& s = *impl_;
    boost::system::error_code ec;
    if (s.options.listen_fd >= 0) {
        sockaddr_storage local{};
        socklen_t length = sizeof local;
        if (::getsockname(s.options.listen_fd, reinterpret_cast<sockaddr*>(&local), &length) != 0 ||
            (local.ss_family != AF_INET && local.ss_family != AF_INET6)) {
            throw std::system_error(
                std::error_code(errno != 0 ? errno : ENOTSOCK, std::generic_category()),
                "OpenIGTLink: the inherited socket 'igtl' is not a TCP socket");
        }
        s.acceptor.assign(
            local.ss_family == AF_INET ? Tcp::v4() : Tcp::v6(), s.options.listen_fd, ec);
        if (ec) {
            throw std::system_error(ec, "OpenIGTLink: cannot adopt the inherited socket");
        }
    } else {
        const auto address = asio::ip::make_address(s.options.bind_address, ec);
        if (ec) {
            throw std::system_error(
                ec, "OpenIGTLink: '" + s.options.bind_address + "' is not an IP address");
        }
        const Tcp::endpoint endpoint(address, s.options.port);
        const std::string where = s.options.bind_address + ":" + std::to_string(s.options.port);
        s.acceptor.open(endpoint.protocol(), ec);
        if (!ec) {
            s.acceptor.set_option(Tcp::acceptor::reuse_address(true), ec);
        }
        if (!ec) {
            s.acceptor.bind(endpoint, ec);
        }
        if (!ec) {
            s.acceptor.listen(asio::socket_base::max_listen_connections, ec);
        }
        if (ec) {
            throw std::system_error(ec, "OpenIGTLink: cannot listen on " + where);
        }
        if (!address.is_loopback()) {
            s.logger->warn(
                "OpenIGTLink listens on {}, not only on loopback: any host that "
                "reaches this address can read the pointer's poses",
                where);
        }
    }
    s.acceptor.non_blocking(true, ec);
    s.port = s.acceptor.local_endpoint(ec).port();
    s.logger->info("OpenIGTLink server on {}:{}{}",
                   s.acceptor.local_endpoint(ec).address().to_string(ec),
                   s.port,
                   s.options.listen_fd >= 0 ? " (socket activation)" : "");
    s.accept();
}

void IgtlServer::stop(const igtl::Status* farewell) {
    Impl& s = *impl_;
    if (s.stopped) {
        return;
    }
    s.stopped = true;
    boost::system::error_code ec;
    s.acceptor.close(ec);
    s.accept_timer.cancel();
    Bytes last;
    if (farewell != nullptr) {
        last = share(igtl::encode_status(s.options.status_device, *farewell, wall_now()));
    }
    s.iterating = true;
    for (auto& session : s.sessions) {
        if (last) {
            session->enqueue(last, kReliable);
        }
        session->close_after_flush();
    }
    s.iterating = false;
    s.reap();
}

void IgtlServer::publish_pose(unsigned tool,
                              const std::string& name,
                              const igtl::Pose& pose,
                              igtl::Timestamp ts) noexcept {
    Impl& s = *impl_;
    if (tool >= kMaxTools || s.stopped) {
        return;
    }
    try {
        Impl::ToolState& state = s.tools[tool];
        state.known = true;
        state.name = name;
        state.pose = pose;
        state.ts = ts;
        state.transform = share(igtl::encode_transform(name, pose, ts));
        if (s.sessions.empty()) {
            return;
        }
        s.broadcast(state.transform, static_cast<int>(tool));
        // TDATA: packed once for all clients that are due.
        const auto now = Clock::now();
        Bytes tdata;
        s.iterating = true;
        for (auto& session : s.sessions) {
            if (session->wants_tdata(now)) {
                if (!tdata) {
                    tdata = s.tdata_now();
                }
                session->sent_tdata(now);
                session->enqueue(tdata, kTdataSlot);
            }
        }
        s.iterating = false;
        s.reap();
    } catch (const std::exception& e) {
        s.iterating = false;
        s.logger->error("OpenIGTLink: cannot publish a pose: {}", e.what());  // bad_alloc
    }
}

void IgtlServer::publish_string(const std::string& name,
                                std::string_view text,
                                igtl::Timestamp ts) noexcept {
    Impl& s = *impl_;
    if (s.stopped || s.sessions.empty()) {
        return;
    }
    try {
        s.broadcast(share(igtl::encode_string(name, text, ts)), kReliable);
    } catch (const std::exception& e) {
        s.logger->error("OpenIGTLink: cannot publish a STRING: {}", e.what());
    }
}

void IgtlServer::publish_status(const igtl::Status& status, igtl::Timestamp ts) noexcept {
    Impl& s = *impl_;
    if (s.stopped) {
        return;
    }
    try {
        s.status = share(igtl::encode_status(s.options.status_device, status, ts));
        s.broadcast(s.status, kReliable);
    } catch (const std::exception& e) {
        s.logger->error("OpenIGTLink: cannot publish a STATUS: {}", e.what());
    }
}

std::size_t IgtlServer::client_count() const noexcept {
    return static_cast<std::size_t>(std::count_if(impl_->sessions.begin(),
                                                  impl_->sessions.end(),
                                                  [](const auto& s) { return !s->closed(); }));
}

const IgtlServerStats& IgtlServer::stats() const noexcept {
    return impl_->stats;
}

std::uint16_t IgtlServer::bound_port() const noexcept {
    return impl_->port;
}

}  // namespace zstar::daemon
