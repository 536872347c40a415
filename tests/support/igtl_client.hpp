// A blocking OpenIGTLink test client: TCP to 127.0.0.1, messages split and decoded by Debian's
// OpenIGTLink library (igtl::MessageHeader, igtl::TransformMessage, ...), every read with a
// deadline. Two transports: the library's own igtl::ClientSocket (what navigation software
// uses), or a plain POSIX socket (for a small SO_RCVBUF set before connect(), hostile bytes,
// and telling a reset from a timeout).
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <igtlClientSocket.h>
#include <igtlMessageHeader.h>

namespace zstar::test {

/// A TCP port on 127.0.0.1 that was free a moment ago (bound to port 0, read, closed). Another
/// process may take it meanwhile: callers retry on EADDRINUSE.
std::uint16_t free_tcp_port();
/// A listening TCP socket on 127.0.0.1 with a port the kernel picked (as systemd would pass
/// it); -1 on failure. `port` receives the port.
int listening_tcp_socket(std::uint16_t& port);
/// Descriptors open in this process (/proc/self/fd).
std::size_t open_fd_count();

/// One message as received.
struct IgtlMessage {
    std::string type;    ///< header type name ("TRANSFORM", "STRING", ...)
    std::string device;  ///< header device name
    std::uint16_t version = 0;
    double timestamp = 0;  ///< header time stamp, Unix seconds
    std::string bytes;     ///< header + body as on the wire
    std::chrono::steady_clock::time_point received;
    ::igtl::MessageHeader::Pointer header;  ///< the library's unpacked header
    [[nodiscard]] std::size_t body_size() const;
};

using Matrix = std::array<std::array<double, 4>, 4>;

struct StringBody {
    unsigned encoding = 0;
    std::string text;
};
struct StatusBody {
    int code = 0;
    std::int64_t subcode = 0;
    std::string error_name;
    std::string text;
};
struct TdataElement {
    std::string name;
    int type = 0;
    Matrix matrix{};
};

// Bodies, unpacked by the library with its CRC check; nullopt if it refuses them.
std::optional<Matrix> decode_transform(const IgtlMessage& m);
std::optional<StringBody> decode_string(const IgtlMessage& m);
std::optional<StatusBody> decode_status(const IgtlMessage& m);
std::optional<std::vector<TdataElement>> decode_tdata(const IgtlMessage& m);
std::optional<std::vector<std::string>> decode_capability(const IgtlMessage& m);
std::optional<int> decode_rts_tdata(const IgtlMessage& m);

// Requests, packed by the library.
std::string get_status_request();
std::string get_transform_request(const std::string& device);
std::string get_capability_request();
std::string start_tdata_request(int resolution_ms, const std::string& coordinate = "Patient");
std::string stop_tdata_request();
/// A 58-byte header written by hand (any field value, for hostile input). `device` and `type`
/// are copied as they are, cut to their field, without a NUL when they fill it.
std::string raw_header(std::uint16_t version,
                       std::string_view type,
                       std::string_view device,
                       std::uint64_t body_size,
                       std::uint64_t crc);

class IgtlClient {
public:
    enum class Transport { Library, Posix };

    /// Connects to 127.0.0.1:port. `receive_buffer` (SO_RCVBUF, before connect) needs Posix.
    explicit IgtlClient(std::uint16_t port,
                        Transport transport = Transport::Library,
                        int receive_buffer = 0);
    ~IgtlClient();
    IgtlClient(const IgtlClient&) = delete;
    IgtlClient& operator=(const IgtlClient&) = delete;

    [[nodiscard]] bool connected() const noexcept { return connected_; }
    bool send(std::string_view bytes);
    /// The next complete message, or nullopt at the deadline or end of stream.
    std::optional<IgtlMessage> next(std::chrono::milliseconds timeout);
    /// Reads until a message of `type` (others are counted in skipped()).
    std::optional<IgtlMessage> next_of(const std::string& type, std::chrono::milliseconds timeout);
    /// Reads and discards until the server closes the connection; false at the deadline.
    bool wait_closed(std::chrono::milliseconds timeout);
    [[nodiscard]] bool closed_by_peer() const noexcept { return eof_; }
    [[nodiscard]] std::size_t skipped() const noexcept { return skipped_; }
    /// Bytes received but not yet a complete message.
    [[nodiscard]] std::size_t buffered() const noexcept { return buffer_.size(); }
    void close();

private:
    /// Appends what arrives within `timeout` to buffer_; false on timeout or end of stream.
    bool read_some(std::chrono::milliseconds timeout);

    Transport transport_;
    ::igtl::ClientSocket::Pointer library_;
    int fd_ = -1;
    bool connected_ = false;
    bool eof_ = false;
    std::string buffer_;
    std::size_t skipped_ = 0;
};

}  // namespace zstar::test
