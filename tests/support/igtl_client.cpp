// IgtlClient implementation: POSIX or ::igtl::ClientSocket transport, library decoding.
#include "igtl_client.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include <igtlCapabilityMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_capability.h>
#include <igtl_util.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <arpa/inet.h>
#include <netinet/in.h>

namespace zstar::test {
namespace {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kHeaderSize = 58;
/// No message zstard sends comes near this; a larger size means a broken stream.
constexpr std::size_t kMaxBody = 1U << 20;

sockaddr_in loopback(std::uint16_t port) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    return a;
}

Matrix to_matrix(::igtl::Matrix4x4& m) {
    Matrix out{};
    for (std::size_t r = 0; r < 4; ++r) {
        for (std::size_t c = 0; c < 4; ++c) {
            out[r][c] = static_cast<double>(m[r][c]);
        }
    }
    return out;
}

/// The message's body unpacked by the library into a fresh M (CRC checked), or null.
template <typename M>
typename M::Pointer unpack(const IgtlMessage& in) {
    auto m = M::New();
    m->SetMessageHeader(in.header);
    m->AllocatePack();
    const std::size_t body = in.body_size();
    if (static_cast<std::size_t>(m->GetPackBodySize()) != body) {
        return nullptr;
    }
    if (body > 0) {
        std::memcpy(m->GetPackBodyPointer(), in.bytes.data() + kHeaderSize, body);
    }
    const int r = m->Unpack(1);
    if ((r & ::igtl::MessageHeader::UNPACK_BODY) == 0) {
        return nullptr;
    }
    return m;
}

template <typename M>
std::string pack(typename M::Pointer& m) {
    m->Pack();
    return std::string(static_cast<const char*>(m->GetPackPointer()),
                       static_cast<std::size_t>(m->GetPackSize()));
}

void put_be(std::string& out, std::uint64_t v, int bytes) {
    for (int i = bytes - 1; i >= 0; --i) {
        out.push_back(static_cast<char>((v >> (8 * i)) & 0xFFU));
    }
}

}  // namespace

std::uint16_t free_tcp_port() {
    std::uint16_t port = 0;
    const int fd = listening_tcp_socket(port);
    if (fd >= 0) {
        ::close(fd);
    }
    return port;
}

int listening_tcp_socket(std::uint16_t& port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return -1;
    }
    sockaddr_in a = loopback(0);
    socklen_t length = sizeof a;
    // NOLINTBEGIN(cppcoreguidelines-pro-type-reinterpret-cast): the sockets API
    if (::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 ||
        ::listen(fd, SOMAXCONN) != 0 ||
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &length) != 0) {
        ::close(fd);
        return -1;
    }
    // NOLINTEND(cppcoreguidelines-pro-type-reinterpret-cast)
    port = ntohs(a.sin_port);
    return fd;
}

std::size_t open_fd_count() {
    std::error_code ec;
    std::size_t n = 0;
    for (auto it = std::filesystem::directory_iterator("/proc/self/fd", ec);
         !ec && it != std::filesystem::directory_iterator();
         it.increment(ec)) {
        ++n;
    }
    return n;
}

std::size_t IgtlMessage::body_size() const {
    return bytes.size() >= kHeaderSize ? bytes.size() - kHeaderSize : 0;
}

// --- decoding
// --------------------------------------------------------------------------------------

std::optional<Matrix> decode_transform(const IgtlMessage& in) {
    auto m = unpack<::igtl::TransformMessage>(in);
    if (!m) {
        return std::nullopt;
    }
    ::igtl::Matrix4x4 matrix;
    m->GetMatrix(matrix);
    return to_matrix(matrix);
}

std::optional<StringBody> decode_string(const IgtlMessage& in) {
    auto m = unpack<::igtl::StringMessage>(in);
    if (!m) {
        return std::nullopt;
    }
    return StringBody{m->GetEncoding(), m->GetString()};
}

std::optional<StatusBody> decode_status(const IgtlMessage& in) {
    auto m = unpack<::igtl::StatusMessage>(in);
    if (!m) {
        return std::nullopt;
    }
    return StatusBody{m->GetCode(), m->GetSubCode(), m->GetErrorName(), m->GetStatusString()};
}

std::optional<std::vector<TdataElement>> decode_tdata(const IgtlMessage& in) {
    auto m = unpack<::igtl::TrackingDataMessage>(in);
    if (!m) {
        return std::nullopt;
    }
    std::vector<TdataElement> out;
    for (int i = 0; i < m->GetNumberOfTrackingDataElements(); ++i) {
        ::igtl::TrackingDataElement::Pointer e;
        m->GetTrackingDataElement(i, e);
        ::igtl::Matrix4x4 matrix;
        e->GetMatrix(matrix);
        out.push_back(TdataElement{e->GetName(), e->GetType(), to_matrix(matrix)});
    }
    return out;
}

std::optional<std::vector<std::string>> decode_capability(const IgtlMessage& in) {
    // Through the library's C layer: CapabilityMessage::UnpackBody() of 1.11 never frees the
    // igtl_capability_info it fills (LeakSanitizer would fail the suite).
    if (in.type != "CAPABILITY" || in.bytes.size() < kHeaderSize) {
        return std::nullopt;
    }
    auto* body = reinterpret_cast<unsigned char*>(const_cast<char*>(in.bytes.data() + kHeaderSize));
    std::uint64_t header_crc = 0;
    for (std::size_t i = kHeaderSize - 8; i < kHeaderSize; ++i) {
        header_crc = (header_crc << 8) | static_cast<unsigned char>(in.bytes[i]);
    }
    if (crc64(body, in.body_size(), crc64(nullptr, 0, 0ULL)) != header_crc) {
        return std::nullopt;
    }
    igtl_capability_info info;
    igtl_capability_init_info(&info);
    if (igtl_capability_unpack(body, &info, in.body_size()) == 0) {
        return std::nullopt;
    }
    std::vector<std::string> types;
    for (igtl_uint32 i = 0; i < info.ntypes; ++i) {
        // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): NUL-terminated by unpack
        types.emplace_back(reinterpret_cast<const char*>(info.typenames[i]));
    }
    if (info.ntypes > 0) {
        igtl_capability_free_info(&info);
    }
    return types;
}

std::optional<int> decode_rts_tdata(const IgtlMessage& in) {
    auto m = unpack<::igtl::RTSTrackingDataMessage>(in);
    if (!m) {
        return std::nullopt;
    }
    return static_cast<int>(m->GetStatus());
}

// --- requests
// --------------------------------------------------------------------------------------

std::string get_status_request() {
    auto m = ::igtl::GetStatusMessage::New();
    m->SetDeviceName("");
    return pack<::igtl::GetStatusMessage>(m);
}

std::string get_transform_request(const std::string& device) {
    auto m = ::igtl::GetTransformMessage::New();
    m->SetDeviceName(device.c_str());
    return pack<::igtl::GetTransformMessage>(m);
}

std::string get_capability_request() {
    auto m = ::igtl::GetCapabilityMessage::New();
    m->SetDeviceName("");
    return pack<::igtl::GetCapabilityMessage>(m);
}

std::string start_tdata_request(int resolution_ms, const std::string& coordinate) {
    auto m = ::igtl::StartTrackingDataMessage::New();
    m->SetDeviceName("");
    m->SetResolution(resolution_ms);
    m->SetCoordinateName(coordinate.c_str());
    return pack<::igtl::StartTrackingDataMessage>(m);
}

std::string stop_tdata_request() {
    auto m = ::igtl::StopTrackingDataMessage::New();
    m->SetDeviceName("");
    return pack<::igtl::StopTrackingDataMessage>(m);
}

std::string raw_header(std::uint16_t version,
                       std::string_view type,
                       std::string_view device,
                       std::uint64_t body_size,
                       std::uint64_t crc) {
    std::string out;
    put_be(out, version, 2);
    std::string t(type.substr(0, std::min<std::size_t>(type.size(), 12)));
    t.resize(12, '\0');
    std::string d(device.substr(0, std::min<std::size_t>(device.size(), 20)));
    d.resize(20, '\0');
    out += t;
    out += d;
    put_be(out, 0, 8);  // time stamp
    put_be(out, body_size, 8);
    put_be(out, crc, 8);
    return out;
}

// --- client
// ----------------------------------------------------------------------------------------

IgtlClient::IgtlClient(std::uint16_t port, Transport transport, int receive_buffer)
    : transport_(transport) {
    if (transport_ == Transport::Library) {
        library_ = ::igtl::ClientSocket::New();
        connected_ = library_->ConnectToServer("127.0.0.1", port) == 0;
        return;
    }
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) {
        return;
    }
    if (receive_buffer > 0) {
        ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
    }
    const sockaddr_in a = loopback(port);
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): the sockets API
    if (::connect(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
        ::close(fd_);
        fd_ = -1;
        return;
    }
    connected_ = true;
}

IgtlClient::~IgtlClient() {
    close();
}

void IgtlClient::close() {
    if (library_) {
        library_->CloseSocket();
    }
    if (fd_ >= 0) {
        ::close(fd_);
        fd_ = -1;
    }
    connected_ = false;
}

bool IgtlClient::send(std::string_view bytes) {
    if (!connected_) {
        return false;
    }
    if (transport_ == Transport::Library) {
        return library_->Send(bytes.data(), static_cast<int>(bytes.size())) == 1;
    }
    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::send(fd_, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
        if (n <= 0) {
            return false;
        }
        done += static_cast<std::size_t>(n);
    }
    return true;
}

bool IgtlClient::read_some(std::chrono::milliseconds timeout) {
    if (!connected_ || eof_) {
        return false;
    }
    std::array<char, 16384> chunk{};
    const int ms = static_cast<int>(std::max<std::chrono::milliseconds::rep>(1, timeout.count()));
    ssize_t n = 0;
    if (transport_ == Transport::Library) {
        // With a receive timeout set, Receive(..., readFully=0) returns what one recv() gives:
        // -1 on timeout, 0 at the end of the stream.
        library_->SetReceiveTimeout(ms);
        n = library_->Receive(chunk.data(), static_cast<int>(chunk.size()), 0);
        if (n < 0) {
            return false;
        }
    } else {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, ms) <= 0) {
            return false;
        }
        n = ::recv(fd_, chunk.data(), chunk.size(), 0);
        if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
            return false;
        }
    }
    if (n <= 0) {
        eof_ = true;  // end of stream, or a reset
        return false;
    }
    buffer_.append(chunk.data(), static_cast<std::size_t>(n));
    return true;
}

std::optional<IgtlMessage> IgtlClient::next(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
        if (buffer_.size() >= kHeaderSize) {
            auto header = ::igtl::MessageHeader::New();
            header->InitPack();
            std::memcpy(header->GetPackPointer(), buffer_.data(), kHeaderSize);
            header->Unpack();
            const auto body = static_cast<std::size_t>(std::max(0, header->GetBodySizeToRead()));
            if (body > kMaxBody) {
                eof_ = true;  // not a stream this client can follow
                return std::nullopt;
            }
            if (buffer_.size() >= kHeaderSize + body) {
                IgtlMessage m;
                m.type = header->GetDeviceType();
                m.device = header->GetDeviceName();
                m.version =
                    static_cast<std::uint16_t>((static_cast<unsigned char>(buffer_[0]) << 8) |
                                               static_cast<unsigned char>(buffer_[1]));
                unsigned sec = 0;
                unsigned frac = 0;
                header->GetTimeStamp(&sec, &frac);
                m.timestamp = static_cast<double>(sec) + static_cast<double>(frac) / 4294967296.0;
                m.bytes = buffer_.substr(0, kHeaderSize + body);
                m.received = Clock::now();
                m.header = header;
                buffer_.erase(0, kHeaderSize + body);
                return m;
            }
        }
        const auto now = Clock::now();
        if (now >= deadline || eof_ || !connected_) {
            return std::nullopt;
        }
        static_cast<void>(
            read_some(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now) +
                      std::chrono::milliseconds(1)));
    }
}

std::optional<IgtlMessage> IgtlClient::next_of(const std::string& type,
                                               std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
        const auto left =
            std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
        auto m = next(std::max(left, std::chrono::milliseconds(0)));
        if (!m) {
            return std::nullopt;
        }
        if (m->type == type) {
            return m;
        }
        ++skipped_;
    }
}

bool IgtlClient::wait_closed(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (!eof_) {
        const auto now = Clock::now();
        if (now >= deadline) {
            return false;
        }
        static_cast<void>(
            read_some(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - now)));
        buffer_.clear();
    }
    return true;
}

}  // namespace zstar::test
