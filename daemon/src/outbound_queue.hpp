// One client's messages waiting to be written to a non-blocking stream socket, for both servers
// (Unix-socket JSON lines, OpenIGTLink over TCP). Messages are shared between clients and
// written whole and in order: a send cut short remembers how far into its first message it got,
// and the rest of that message always goes out before anything else. One sendmsg gathers up to
// kMaxGather messages (Asio's async_write would split them into 16-buffer calls and post a
// completion for each). Sans-I/O apart from send(); single-threaded.
#pragma once

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstddef>
#include <deque>
#include <memory>
#include <string>

#include <sys/socket.h>
#include <sys/uio.h>

namespace zstar::daemon {

class OutboundQueue {
public:
    using Message = std::shared_ptr<const std::string>;
    /// Slot of a message that is never replaced (replies, strokes, STATUS ...).
    static constexpr int kReliable = -1;
    static constexpr std::size_t kMaxGather = 128;

    enum class SendResult {
        Drained,     ///< everything queued is written
        WouldBlock,  ///< the socket is full: wait for POLLOUT, then send() again
        Failed,      ///< the connection is broken (`error` holds errno)
    };

    /// Appends `message` (tagged with `slot`); an empty one is ignored, since a send of 0
    /// bytes would never drain. A `reply` is counted apart as well (reply_bytes(), replies()):
    /// it was made for this client alone, so unlike a shared message every byte of it is memory
    /// this client holds.
    void push(Message message, int slot = kReliable, bool reply = false) {
        if (!message || message->empty()) {
            return;
        }
        bytes_ += message->size();
        if (reply) {
            reply_bytes_ += message->size();
            ++replies_;
        }
        queue_.push_back(Entry{std::move(message), slot, reply});
    }

    /// Newest wins: puts `message` in place of the last unsent message of `slot`, provided no
    /// reliable message was queued after it (that would move the new one before it) and it has
    /// not started to go out. False if there is none: then push() it.
    bool replace_unsent(int slot, const Message& message) {
        for (std::size_t i = queue_.size(); i-- > 0;) {
            Entry& e = queue_[i];
            if (e.slot == kReliable || (i == 0 && front_written_ > 0)) {
                return false;
            }
            if (e.slot == slot) {
                bytes_ = bytes_ - e.message->size() + message->size();
                e.message = message;
                return true;
            }
        }
        return false;
    }

    /// Writes as much as the socket takes without blocking (MSG_NOSIGNAL: a peer that went
    /// away gives EPIPE, never SIGPIPE).
    SendResult send(int fd, int& error) noexcept {
        while (!queue_.empty()) {
            std::array<iovec, kMaxGather> iov{};
            const std::size_t n = std::min(queue_.size(), kMaxGather);
            for (std::size_t i = 0; i < n; ++i) {
                const std::string& m = *queue_[i].message;
                const std::size_t skip = i == 0 ? front_written_ : 0;
                // NOLINTNEXTLINE(cppcoreguidelines-pro-type-const-cast): iovec is not const
                iov[i].iov_base = const_cast<char*>(m.data() + skip);
                iov[i].iov_len = m.size() - skip;
            }
            msghdr msg{};
            msg.msg_iov = iov.data();
            msg.msg_iovlen = n;
            const ssize_t sent = ::sendmsg(fd, &msg, MSG_DONTWAIT | MSG_NOSIGNAL);
            if (sent < 0) {
                if (errno == EINTR) {
                    continue;
                }
                if (errno == EAGAIN) {  // == EWOULDBLOCK on Linux
                    return SendResult::WouldBlock;
                }
                error = errno;
                return SendResult::Failed;
            }
            consume(static_cast<std::size_t>(sent));
        }
        return SendResult::Drained;
    }

    void clear() noexcept {
        queue_.clear();
        queue_.shrink_to_fit();
        front_written_ = 0;
        bytes_ = 0;
        reply_bytes_ = 0;
        replies_ = 0;
    }
    [[nodiscard]] bool empty() const noexcept { return queue_.empty(); }
    /// Sizes of the queued messages, added up (the one partly sent counts whole).
    [[nodiscard]] std::size_t bytes() const noexcept { return bytes_; }
    /// Messages queued (the one partly sent included).
    [[nodiscard]] std::size_t size() const noexcept { return queue_.size(); }
    /// The replies among them: their sizes added up, and how many.
    [[nodiscard]] std::size_t reply_bytes() const noexcept { return reply_bytes_; }
    [[nodiscard]] std::size_t replies() const noexcept { return replies_; }

private:
    struct Entry {
        Message message;
        int slot = kReliable;
        bool reply = false;
    };

    /// Drops the messages a send took whole and remembers how far into the next one it got.
    void consume(std::size_t sent) noexcept {
        while (sent > 0 && !queue_.empty()) {
            const std::size_t left = queue_.front().message->size() - front_written_;
            if (sent < left) {
                front_written_ += sent;
                return;
            }
            sent -= left;
            const Entry& done = queue_.front();
            bytes_ -= done.message->size();
            if (done.reply) {
                reply_bytes_ -= done.message->size();
                --replies_;
            }
            queue_.pop_front();
            front_written_ = 0;
        }
    }

    std::deque<Entry> queue_;
    std::size_t front_written_ = 0;  ///< bytes of queue_.front() already sent
    std::size_t bytes_ = 0;          ///< sizes of the queued messages, added up
    std::size_t reply_bytes_ = 0;    ///< the same for the replies among them
    std::size_t replies_ = 0;
};

}  // namespace zstar::daemon
