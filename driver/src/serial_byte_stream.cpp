// Serial port: raw termios, exclusive open, I/O on Asio's reactor, disconnect classification.
#include "zstar/driver/serial_byte_stream.hpp"

#include <cerrno>
#include <memory>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <boost/version.hpp>

#include "zstar/driver/error.hpp"

// The reactor glue below is written against Boost 1.74's detail::epoll_reactor (Asio's internal
// interface); other versions use Asio's stream_descriptor.
#if defined(BOOST_ASIO_HAS_EPOLL) && BOOST_VERSION / 100 == 1074
#define ZSTAR_DRAINING_READS 1
#else
#define ZSTAR_DRAINING_READS 0
#endif

namespace zstar::driver {
namespace {

std::error_code last_error() {
    return {errno, std::system_category()};
}

/// cfmakeraw plus the explicit bits gpsd clears: no echo, no canonical mode, no signals, no
/// input translation or software flow control, no output processing, 8 data bits, receiver on,
/// modem lines ignored.
bool make_raw(int fd, const SerialOptions& options, std::error_code& ec) {
    termios tio{};
    if (::tcgetattr(fd, &tio) != 0) {
        ec = last_error();
        return false;
    }
    ::cfmakeraw(&tio);
    tio.c_iflag &= ~static_cast<tcflag_t>(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR |
                                          ICRNL | IXON | IXOFF | IXANY);
    tio.c_oflag &= ~static_cast<tcflag_t>(OPOST);
    tio.c_lflag &= ~static_cast<tcflag_t>(ECHO | ECHOE | ECHOK | ECHONL | ICANON | ISIG | IEXTEN);
    tio.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | CSTOPB | CRTSCTS);
    tio.c_cflag |= static_cast<tcflag_t>(CS8 | CREAD | CLOCAL);
    if (options.hangup_on_close) {
        tio.c_cflag |= static_cast<tcflag_t>(HUPCL);
    } else {
        tio.c_cflag &= ~static_cast<tcflag_t>(HUPCL);
    }
    // Non-blocking reads make VMIN/VTIME irrelevant; set them to "return what is there".
    tio.c_cc[VMIN] = 1;
    tio.c_cc[VTIME] = 0;
    // The CDC-ACM stick ignores line coding; 115200 is what third-party code used.
    ::cfsetispeed(&tio, B115200);
    ::cfsetospeed(&tio, B115200);
    if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
        ec = last_error();
        return false;
    }
    return true;
}

}  // namespace

std::error_code classify_io_error(const std::error_code& ec) noexcept {
    if (!ec) {
        return ec;
    }
    if (ec.category() == std::system_category() || ec.category() == std::generic_category()) {
        switch (ec.value()) {
            case EIO:
            case ENODEV:
            case ENXIO:
            case EBADF:
            case EPIPE:
                return make_error_code(Errc::Disconnected);
            default:
                return ec;
        }
    }
    return ec;
}

namespace {

/// Asio's codes to the driver's: end of file and the hang-up errnos mean "disconnected".
std::error_code classify(const boost::system::error_code& ec) noexcept {
    if (!ec) {
        return {};
    }
    if (ec == boost::asio::error::eof) {
        return make_error_code(Errc::Disconnected);
    }
    if (ec == boost::asio::error::operation_aborted) {
        return std::make_error_code(std::errc::operation_canceled);
    }
    if (ec.category() == boost::system::system_category()) {
        return classify_io_error(std::error_code(ec.value(), std::system_category()));
    }
    return ec;
}

/// Completes a read as the ByteStream contract says: a read of 0 bytes without error is end of
/// file on a tty (the device is gone).
void finish_read(const ByteStream::ReadHandler& handler,
                 const boost::system::error_code& ec,
                 std::size_t n) {
    if (!ec && n == 0) {
        handler(make_error_code(Errc::Disconnected), 0);
        return;
    }
    handler(classify(ec), n);
}

}  // namespace

#if ZSTAR_DRAINING_READS

namespace {

namespace asio_detail = boost::asio::detail;

/// What the read and the write share: the executor and handler they complete on, and the
/// completion, which frees the operation before its upcall (the upcall usually starts the next
/// one). `Derived` supplies `perform` (the system call, run by the reactor) and `finish` (how the
/// result reaches the ByteStream handler).
template <typename Derived, typename Handler>
class TtyOp : public asio_detail::reactor_op {
protected:
    TtyOp(boost::asio::any_io_executor executor, int fd, Handler handler)
        : reactor_op(boost::system::error_code(), &TtyOp::do_perform, &TtyOp::do_complete)
        , executor_(std::move(executor))
        , fd_(fd)
        , handler_(std::move(handler)) {}

    int fd() const { return fd_; }

private:
    static status do_perform(reactor_op* base) { return static_cast<Derived*>(base)->perform(); }

    /// owner == nullptr: the io_context is being destroyed with the operation pending; only free
    /// it.
    static void do_complete(void* owner,
                            asio_detail::operation* base,
                            const boost::system::error_code& /*unused*/,
                            std::size_t /*unused*/) {
        std::unique_ptr<Derived> op(static_cast<Derived*>(base));
        if (owner == nullptr) {
            return;
        }
        auto executor = std::move(op->executor_);
        const auto ec = op->ec_;
        const auto n = op->bytes_transferred_;
        auto handler = std::move(op->handler_);
        op.reset();
        // As Asio's own operations complete: inline when this thread runs the io_context.
        boost::asio::dispatch(
            executor, [handler = std::move(handler), ec, n] { Derived::finish(handler, ec, n); });
    }

    boost::asio::any_io_executor executor_;
    int fd_;
    Handler handler_;
};

/// One read of what the tty holds, performed by the reactor: at once when it is started (unless
/// the previous read drained the tty) and again on each readiness edge. A read that returns less
/// than the buffer reports "done and exhausted", so the reactor queues the next read without
/// trying it until epoll reports the descriptor again: one read per frame, none that returns
/// EAGAIN. A full buffer reports "done": the next read is tried at once (reading stays bounded
/// by the buffer, and the handler runs between two reads).
class ReadOp final : public TtyOp<ReadOp, ByteStream::ReadHandler> {
public:
    ReadOp(boost::asio::any_io_executor executor,
           int fd,
           std::span<std::byte> buffer,
           ByteStream::ReadHandler handler)
        : TtyOp(std::move(executor), fd, std::move(handler))
        , buffer_(buffer) {}

private:
    friend TtyOp;

    status perform() {
        for (;;) {
            const ssize_t n = ::read(fd(), buffer_.data(), buffer_.size());
            if (n > 0) {
                bytes_transferred_ = static_cast<std::size_t>(n);
                return bytes_transferred_ < buffer_.size() ? done_and_exhausted : done;
            }
            if (n == 0) {
                ec_ = boost::asio::error::eof;
                return done;
            }
            if (errno == EINTR) {
                continue;
            }
            if (errno == EAGAIN) {  // == EWOULDBLOCK on Linux
                return not_done;    // woken for nothing (the bytes went to the previous read)
            }
            ec_ = boost::system::error_code(errno, boost::asio::error::get_system_category());
            return done;
        }
    }

    static void finish(const ByteStream::ReadHandler& handler,
                       const boost::system::error_code& ec,
                       std::size_t n) {
        finish_read(handler, ec, n);
    }

    std::span<std::byte> buffer_;
};

/// Writes all of `bytes`: at once if the tty takes them, the rest on writability (EPOLLOUT).
class WriteOp final : public TtyOp<WriteOp, ByteStream::WriteHandler> {
public:
    WriteOp(boost::asio::any_io_executor executor,
            int fd,
            std::span<const std::byte> bytes,
            ByteStream::WriteHandler handler)
        : TtyOp(std::move(executor), fd, std::move(handler))
        , bytes_(bytes) {}

private:
    friend TtyOp;

    status perform() {
        while (bytes_transferred_ < bytes_.size()) {
            const auto rest = bytes_.subspan(bytes_transferred_);
            const ssize_t n = ::write(fd(), rest.data(), rest.size());
            if (n > 0) {
                bytes_transferred_ += static_cast<std::size_t>(n);
                continue;
            }
            if (n < 0 && errno == EINTR) {
                continue;
            }
            if (n == 0 || errno == EAGAIN) {
                return not_done;  // the rest when the tty is writable again
            }
            ec_ = boost::system::error_code(errno, boost::asio::error::get_system_category());
            return done;
        }
        return done;
    }

    static void finish(const ByteStream::WriteHandler& handler,
                       const boost::system::error_code& ec,
                       std::size_t n) {
        handler(classify(ec), n);
    }

    std::span<const std::byte> bytes_;
};

}  // namespace

/// The tty registered with the io_context's reactor by hand, as Asio's descriptor service does
/// (epoll, edge-triggered, registered once), but with the read and write operations above.
/// Boost 1.74 only: detail::epoll_reactor is Asio's internal interface, checked against 1.74's
/// sources; other versions take the stream_descriptor below.
class SerialByteStream::Port {
public:
    Port(boost::asio::any_io_executor executor, int fd)
        : executor_(std::move(executor))
        , reactor_(boost::asio::use_service<asio_detail::reactor>(
              boost::asio::query(executor_, boost::asio::execution::context)))
        , fd_(fd) {
        reactor_.init_task();
        int err = 0;
        const int flags = ::fcntl(fd_, F_GETFL);
        if (flags < 0 ||
            ((flags & O_NONBLOCK) == 0 && ::fcntl(fd_, F_SETFL, flags | O_NONBLOCK) != 0)) {
            err = errno;
        } else {
            err = reactor_.register_descriptor(fd_, data_);
        }
        if (err != 0) {
            reactor_.cleanup_descriptor_data(data_);
            ::close(fd_);
            throw boost::system::system_error(err, boost::asio::error::get_system_category());
        }
    }
    ~Port() { close(); }
    Port(const Port&) = delete;
    Port& operator=(const Port&) = delete;

    void read(std::span<std::byte> buffer, ReadHandler handler) {
        // Closed: data_ is null and the reactor completes the read with bad_descriptor.
        reactor_.start_op(asio_detail::reactor::read_op,
                          fd_,
                          data_,
                          new ReadOp(executor_, fd_, buffer, std::move(handler)),
                          false,
                          true);
    }

    void write(std::span<const std::byte> bytes, WriteHandler handler) {
        reactor_.start_op(asio_detail::reactor::write_op,
                          fd_,
                          data_,
                          new WriteOp(executor_, fd_, bytes, std::move(handler)),
                          false,
                          true);
    }

    /// Pending operations complete with operation_aborted.
    void close() noexcept {
        if (fd_ < 0) {
            return;
        }
        reactor_.deregister_descriptor(fd_, data_, false);  // EPOLL_CTL_DEL: fd may be shared
        ::close(fd_);
        fd_ = -1;
        reactor_.cleanup_descriptor_data(data_);
    }

    [[nodiscard]] bool is_open() const noexcept { return fd_ >= 0; }
    [[nodiscard]] int native_handle() const noexcept { return fd_; }

private:
    boost::asio::any_io_executor executor_;
    asio_detail::reactor& reactor_;
    asio_detail::reactor::per_descriptor_data data_ = nullptr;
    int fd_;
};

#else  // other Boost versions: Asio's stream_descriptor (one read more per frame, EAGAIN)

class SerialByteStream::Port {
public:
    Port(boost::asio::any_io_executor executor, int fd)
        : descriptor_(std::move(executor), fd) {}

    void read(std::span<std::byte> buffer, ReadHandler handler) {
        descriptor_.async_read_some(
            boost::asio::buffer(buffer.data(), buffer.size()),
            [handler = std::move(handler)](const boost::system::error_code& ec, std::size_t n) {
                finish_read(handler, ec, n);
            });
    }

    void write(std::span<const std::byte> bytes, WriteHandler handler) {
        boost::asio::async_write(
            descriptor_,
            boost::asio::buffer(bytes.data(), bytes.size()),
            [handler = std::move(handler)](const boost::system::error_code& ec, std::size_t n) {
                handler(classify(ec), n);
            });
    }

    void close() noexcept {
        boost::system::error_code ignored;
        descriptor_.cancel(ignored);
        descriptor_.close(ignored);
    }

    [[nodiscard]] bool is_open() const noexcept { return descriptor_.is_open(); }
    [[nodiscard]] int native_handle() noexcept { return descriptor_.native_handle(); }

private:
    boost::asio::posix::stream_descriptor descriptor_;
};

#endif

SerialByteStream::SerialByteStream(boost::asio::any_io_executor executor, int fd)
    : port_(std::make_unique<Port>(std::move(executor), fd)) {}

SerialByteStream::~SerialByteStream() = default;
std::unique_ptr<SerialByteStream> SerialByteStream::open(boost::asio::any_io_executor executor,
                                                         const std::string& path,
                                                         const SerialOptions& options,
                                                         std::error_code& ec) {
    ec.clear();
    const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        ec = last_error();
        return nullptr;
    }
    // Raw mode first: until it is set the line discipline would echo the stick's output back.
    if (!make_raw(fd, options, ec)) {
        ::close(fd);
        return nullptr;
    }
    if (options.exclusive) {
        if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
            ec = errno == EWOULDBLOCK ? make_error_code(Errc::PortBusy) : last_error();
            ::close(fd);
            return nullptr;
        }
        // Advisory for root (CAP_SYS_ADMIN bypasses it); flock above covers two zstards.
        static_cast<void>(::ioctl(fd, TIOCEXCL));
    }
    static_cast<void>(::tcflush(fd, TCIOFLUSH));
    try {
        return std::make_unique<SerialByteStream>(std::move(executor), fd);
    } catch (const boost::system::system_error& e) {  // epoll refused it; fd is closed
        ec = std::error_code(e.code().value(), std::system_category());
        return nullptr;
    }
}

void SerialByteStream::async_read_some(std::span<std::byte> buffer, ReadHandler handler) {
    port_->read(buffer, std::move(handler));
}

void SerialByteStream::async_write(std::span<const std::byte> bytes, WriteHandler handler) {
    port_->write(bytes, std::move(handler));
}

void SerialByteStream::discard_input() noexcept {
    if (port_->is_open()) {
        static_cast<void>(::tcflush(port_->native_handle(), TCIFLUSH));
    }
}

void SerialByteStream::close() noexcept {
    port_->close();
}

bool SerialByteStream::is_open() const noexcept {
    return port_->is_open();
}

int SerialByteStream::native_handle() const noexcept {
    return port_->native_handle();
}

}  // namespace zstar::driver
