// ByteStream over a tty (the receiver's CDC-ACM port, or a pty in tests), on Boost.Asio.
#pragma once

#include <memory>
#include <string>
#include <system_error>

#include "zstar/driver/asio.hpp"
#include "zstar/driver/byte_stream.hpp"

namespace zstar::driver {

struct SerialOptions {
    bool exclusive = true;  ///< TIOCEXCL + flock(LOCK_EX|LOCK_NB): one owner per port
    /// Keep HUPCL (drop DTR on the last close, the kernel default). The ZSTAR3's reaction to DTR
    /// is undocumented; the default leaves the kernel's behaviour alone.
    bool hangup_on_close = true;
};

/// A tty opened non-blocking and switched to raw mode before any byte is read or written
/// (a fresh ttyACM echoes, and echoed hex digits would be commands to the stick).
///
/// One radio frame costs one epoll_wait and one read(): a read that returns less than the
/// buffer has drained the tty, so the next async_read_some waits for the next edge-triggered
/// readiness instead of trying a read that would return EAGAIN (what Asio's stream_descriptor
/// does in Boost 1.74). Handlers run through `executor`, which must belong to an io_context.
class SerialByteStream final : public ByteStream {
public:
    /// Opens and configures `path`. Errors: the OS error (ENOENT, EACCES, ...) or Errc::PortBusy.
    static std::unique_ptr<SerialByteStream> open(boost::asio::any_io_executor executor,
                                                  const std::string& path,
                                                  const SerialOptions& options,
                                                  std::error_code& ec);

    void async_read_some(std::span<std::byte> buffer, ReadHandler handler) override;
    void async_write(std::span<const std::byte> bytes, WriteHandler handler) override;
    void discard_input() noexcept override;
    void close() noexcept override;
    [[nodiscard]] bool is_open() const noexcept override;
    [[nodiscard]] int native_handle() const noexcept;

    /// Takes `fd` (closed on failure too) and makes it non-blocking. Throws
    /// boost::system::system_error when the reactor refuses it.
    SerialByteStream(boost::asio::any_io_executor executor, int fd);
    ~SerialByteStream() override;
    SerialByteStream(const SerialByteStream&) = delete;
    SerialByteStream& operator=(const SerialByteStream&) = delete;

private:
    class Port;  ///< the descriptor and its registration with the io_context's reactor
    std::unique_ptr<Port> port_;
};

/// Maps end of file, EIO, ENODEV, ENXIO and hang-up to Errc::Disconnected; other codes pass.
std::error_code classify_io_error(const std::error_code& ec) noexcept;

}  // namespace zstar::driver
