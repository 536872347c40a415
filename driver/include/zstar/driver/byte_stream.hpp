// The I/O seam between the receiver session and the port: an asynchronous byte stream.
#pragma once

#include <cstddef>
#include <functional>
#include <span>
#include <system_error>

namespace zstar::driver {

/// A bidirectional byte stream driven by an executor (Asio conventions). Implementations:
/// SerialByteStream (the tty) and, in tests, ScriptedByteStream. Handlers never throw.
class ByteStream {
public:
    using ReadHandler = std::function<void(const std::error_code&, std::size_t)>;
    using WriteHandler = std::function<void(const std::error_code&, std::size_t)>;

    virtual ~ByteStream() = default;

    /// Reads at least one byte into `buffer`, which must stay valid until the handler runs.
    /// End of stream and hang-up complete with Errc::Disconnected; close() completes a pending
    /// read with operation_aborted.
    virtual void async_read_some(std::span<std::byte> buffer, ReadHandler handler) = 0;
    /// Writes all of `bytes` (kept valid by the caller until the handler runs).
    virtual void async_write(std::span<const std::byte> bytes, WriteHandler handler) = 0;
    /// Discards bytes received but not yet read (tcflush on a tty). Best effort.
    virtual void discard_input() noexcept = 0;
    virtual void close() noexcept = 0;
    [[nodiscard]] virtual bool is_open() const noexcept = 0;
};

}  // namespace zstar::driver
