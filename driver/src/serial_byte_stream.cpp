// Serial port: raw termios, exclusive open, Asio reads and writes, disconnect classification.
#include "zstar/driver/serial_byte_stream.hpp"

#include <cerrno>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include "zstar/driver/error.hpp"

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

}  // namespace

SerialByteStream::SerialByteStream(boost::asio::any_io_executor executor, int fd)
    : descriptor_(std::move(executor), fd) {}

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
    return std::make_unique<SerialByteStream>(std::move(executor), fd);
}

void SerialByteStream::async_read_some(std::span<std::byte> buffer, ReadHandler handler) {
    descriptor_.async_read_some(
        boost::asio::buffer(buffer.data(), buffer.size()),
        [handler = std::move(handler)](const boost::system::error_code& ec, std::size_t n) {
            // A read of 0 bytes without error is end of file on a tty: the device is gone.
            if (!ec && n == 0) {
                handler(make_error_code(Errc::Disconnected), 0);
                return;
            }
            handler(classify(ec), n);
        });
}

void SerialByteStream::async_write(std::span<const std::byte> bytes, WriteHandler handler) {
    boost::asio::async_write(
        descriptor_,
        boost::asio::buffer(bytes.data(), bytes.size()),
        [handler = std::move(handler)](const boost::system::error_code& ec, std::size_t n) {
            handler(classify(ec), n);
        });
}

void SerialByteStream::discard_input() noexcept {
    if (descriptor_.is_open()) {
        static_cast<void>(::tcflush(descriptor_.native_handle(), TCIFLUSH));
    }
}

void SerialByteStream::close() noexcept {
    boost::system::error_code ignored;
    descriptor_.cancel(ignored);
    descriptor_.close(ignored);
}

}  // namespace zstar::driver
