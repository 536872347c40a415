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
    [[nodiscard]] bool is_open() const noexcept override { return descriptor_.is_open(); }
    [[nodiscard]] int native_handle() noexcept { return descriptor_.native_handle(); }

    SerialByteStream(boost::asio::any_io_executor executor, int fd);

private:
    boost::asio::posix::stream_descriptor descriptor_;
};

/// Maps end of file, EIO, ENODEV, ENXIO and hang-up to Errc::Disconnected; other codes pass.
std::error_code classify_io_error(const std::error_code& ec) noexcept;

}  // namespace zstar::driver
