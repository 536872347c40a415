// Sans-I/O reader of what an OpenIGTLink client sends: bytes in, requests out. Every header is
// checked before anything is allocated for its body; bodies are kept only for the few request
// types zstard answers (and only when small), others are skipped by their size as the standard
// says. No input can make it allocate more than limits.max_body_bytes or loop.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "zstar/igtl/messages.hpp"

namespace zstar::igtl {

enum class RequestType : std::uint8_t {
    GetStatus,      ///< GET_STATUS
    GetTransform,   ///< GET_TRANS (device name: one tool, empty: all)
    GetCapability,  ///< GET_CAPABIL
    StartTracking,  ///< STT_TDATA (resolution_ms = minimum interval asked for)
    StopTracking,   ///< STP_TDATA
    Other,          ///< any other type: read past, never answered
};

struct Request {
    RequestType type = RequestType::Other;
    std::string type_name;    ///< as sent, printable characters only (for logs)
    std::string device_name;  ///< as sent, up to 20 bytes (a name filling the field has no NUL)
    std::uint16_t header_version = 1;
    std::uint64_t body_size = 0;
    std::int32_t resolution_ms = 0;  ///< StartTracking only
};

/// Problems in the input. Recoverable ones skip one message; fatal ones leave the stream
/// unusable (the caller closes the connection).
enum class ReadError : std::uint8_t {
    BadCrc,        ///< a kept body whose CRC does not match: the request is ignored
    BadBody,       ///< a kept body the library cannot unpack (e.g. STT_TDATA too short)
    BodyTooLarge,  ///< a request type zstard answers, with a body over max_body_bytes: skipped
    BadVersion,    ///< fatal: header version 0 (nothing to trust in it)
    SkipTooLarge,  ///< fatal: a body larger than max_skip_bytes (e.g. a size of 2^63)
};
[[nodiscard]] std::string_view to_string(ReadError e) noexcept;
[[nodiscard]] bool is_fatal(ReadError e) noexcept;

struct ReaderLimits {
    std::size_t max_body_bytes = 4096;           ///< bodies kept for parsing
    std::uint64_t max_skip_bytes = 16ULL << 20;  ///< bodies read past (unknown types)
};

struct ReaderStats {
    std::uint64_t messages = 0;  ///< complete messages seen (requests + skipped + bad)
    std::uint64_t requests = 0;  ///< answered types delivered to the visitor
    std::uint64_t skipped = 0;   ///< other types read past
    std::uint64_t bytes_skipped = 0;
    std::uint64_t errors = 0;
};

class RequestVisitor {
public:
    virtual ~RequestVisitor() = default;
    virtual void on_request(const Request& request) = 0;
    /// `detail` names the message (type, device, size) for a log line.
    virtual void on_error(ReadError error, std::string_view detail) = 0;
};

class RequestReader {
public:
    explicit RequestReader(ReaderLimits limits = {});

    /// Consumes all of `bytes`. Returns false once a fatal error has been reported (then and
    /// for every later call, without reading further).
    bool feed(std::span<const std::uint8_t> bytes, RequestVisitor& visitor);

    [[nodiscard]] bool failed() const noexcept { return failed_; }
    [[nodiscard]] const ReaderStats& stats() const noexcept { return stats_; }
    /// Bytes of a message started but not finished (0 between messages).
    [[nodiscard]] std::size_t pending_bytes() const noexcept;

private:
    enum class State : std::uint8_t { Header, Body, Skip };
    void on_header(RequestVisitor& visitor);
    void on_body(RequestVisitor& visitor);

    ReaderLimits limits_;
    ReaderStats stats_;
    State state_ = State::Header;
    bool failed_ = false;
    std::array<std::uint8_t, kHeaderSize> header_{};
    std::size_t header_fill_ = 0;
    std::vector<std::uint8_t> body_;
    std::size_t body_fill_ = 0;
    std::uint64_t skip_left_ = 0;
    std::uint64_t crc_ = 0;
    Request current_;
};

}  // namespace zstar::igtl
