// The writing half of a client session: its OutboundQueue of whole lines, written to its
// non-blocking Unix socket in gathered sendmsg calls (OutboundQueue::send), a wait for
// writability when the socket is full, and the end of the connection when a write fails.
// Single-threaded: every method runs on the socket's executor.
#pragma once

#include <memory>
#include <string_view>

#include "zstar/driver/asio.hpp"

#include "outbound_queue.hpp"

namespace zstar::daemon {

/// Contract:
/// - push() only queues. flush_soon() asks the owner for one flush() after the current handler
///   (Owner::flush_later), unless a write is already coming, so that everything one handler
///   queues (the samples of every frame one device read carried) leaves in one sendmsg.
/// - flush() and write_now() write what the socket takes at once. If it takes everything, the
///   owner hears on_written(); if it is full, the writer waits for writability and goes on by
///   itself; if the connection is broken, the owner hears on_write_failed() and is expected to
///   close the socket.
/// - Once the owner has closed the socket, nothing more is written or reported: writes stop,
///   a pending wait ends quietly. clear() then frees the queue.
/// - Lines go out whole and in order (OutboundQueue); at most one writability wait is pending,
///   and only while lines are queued (waiting() implies !queue().empty() until clear()).
///
/// Why it cannot re-enter: write_now() is the only place that sends and the only one that
/// starts a wait. While a wait is pending it does nothing (`waiting_`, its one guard): the
/// wait's completion writes everything queued meanwhile, so no second caller can send behind
/// its back or start a second wait. Without one pending, a write runs to its end before it
/// calls the owner, and the owner's reactions (closing the socket, clear()) never write: the
/// callbacks are the last thing write_now() does, so a close from inside them leaves nothing
/// half done.
class ClientWriter {
public:
    using Socket = boost::asio::local::stream_protocol::socket;
    using Line = OutboundQueue::Message;

    /// The session the writer works for. Called on the executor, from inside flush_soon(),
    /// flush(), write_now() or the writability handler.
    class Owner {
    public:
        virtual ~Owner() = default;
        /// Call flush() once the current handler is done (the server posts one flush for all
        /// its clients).
        virtual void flush_later() = 0;
        /// Everything queued has been written.
        virtual void on_written() = 0;
        /// The connection is broken (`reason`: the error); close the socket.
        virtual void on_write_failed(std::string_view reason) = 0;
        /// Held by a pending writability wait: the owner (and the writer) outlive it.
        [[nodiscard]] virtual std::shared_ptr<void> keep_alive() = 0;
    };

    /// `socket` and `owner` outlive the writer (both are the owner's, the writer a member).
    ClientWriter(Socket& socket, Owner& owner) noexcept
        : socket_(socket)
        , owner_(owner) {}

    /// Queues `line` (a `reply` is counted apart: OutboundQueue::push); writes nothing.
    void push(Line line, bool reply = false) {
        queue_.push(std::move(line), OutboundQueue::kReliable, reply);
    }
    /// Asks for a flush() after the current handler, unless one is asked for already or a
    /// writability wait will write the queue anyway.
    void flush_soon();
    /// The flush asked for by flush_soon().
    void flush();
    /// Writes what the socket takes now; does nothing while a writability wait is pending.
    void write_now();
    /// Drops everything queued (the socket is closed).
    void clear() noexcept { queue_.clear(); }

    /// What waits to be written (the queue bounds are the session's business).
    [[nodiscard]] const OutboundQueue& queue() const noexcept { return queue_; }
    /// The socket was full: waiting for it to take more.
    [[nodiscard]] bool waiting() const noexcept { return waiting_; }

private:
    void wait_writable();

    Socket& socket_;
    Owner& owner_;
    OutboundQueue queue_;  ///< not yet fully written
    bool flush_asked_ = false;
    bool waiting_ = false;
};

}  // namespace zstar::daemon
