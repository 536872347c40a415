// igtl-check: a small OpenIGTLink client for checking a set-up before opening 3D Slicer.
#include "igtl_check.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <map>
#include <ostream>
#include <sstream>
#include <vector>

#include <fcntl.h>
#include <igtlCapabilityMessage.h>
#include <igtlMessageHeader.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_capability.h>
#include <igtl_header.h>
#include <igtl_util.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

namespace zstar::ctl {
namespace {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kHeaderSize = IGTL_HEADER_SIZE;
/// zstard's messages are a few hundred bytes; a STRING is at most 64 KiB. A larger body means
/// the peer is not speaking OpenIGTLink (or is sending images, which this check does not show).
constexpr std::uint64_t kMaxBody = 16ULL << 20;

double wall_now() {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch())
        .count();
}

const char* status_name(int code) {
    static const char* const kNames[] = {"INVALID",
                                         "OK",
                                         "UNKNOWN_ERROR",
                                         "PANIC",
                                         "NOT_FOUND",
                                         "ACCESS_DENIED",
                                         "BUSY",
                                         "TIME_OUT",
                                         "OVERFLOW",
                                         "CHECKSUM_ERROR",
                                         "CONFIG_ERROR",
                                         "RESOURCE_ERROR",
                                         "UNKNOWN_INSTRUCTION",
                                         "NOT_READY",
                                         "MANUAL_MODE",
                                         "DISABLED",
                                         "NOT_PRESENT",
                                         "UNKNOWN_VERSION",
                                         "HARDWARE_FAILURE",
                                         "SHUT_DOWN"};
    return code >= 0 && code < 20 ? kNames[code] : "?";
}

/// A connected TCP socket with deadlines; closes on destruction.
class Connection {
public:
    ~Connection() {
        if (fd_ >= 0) {
            ::close(fd_);
        }
    }
    /// "" on success, else why not.
    std::string open(const std::string& host, std::uint16_t port, double timeout_s) {
        addrinfo hints{};
        hints.ai_family = AF_UNSPEC;
        hints.ai_socktype = SOCK_STREAM;
        addrinfo* list = nullptr;
        const int rc = ::getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &list);
        if (rc != 0) {
            return "cannot resolve '" + host + "': " + ::gai_strerror(rc);
        }
        std::string why = "no address";
        for (addrinfo* a = list; a != nullptr && fd_ < 0; a = a->ai_next) {
            const int fd = ::socket(
                a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
            if (fd < 0) {
                why = std::strerror(errno);
                continue;
            }
            int err = 0;
            if (::connect(fd, a->ai_addr, a->ai_addrlen) != 0) {
                err = errno;
                if (err == EINPROGRESS) {
                    pollfd p{fd, POLLOUT, 0};
                    const int n = ::poll(&p, 1, static_cast<int>(timeout_s * 1000));
                    socklen_t len = sizeof err;
                    err = n == 0 ? ETIMEDOUT : 0;
                    if (n > 0) {
                        ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
                    }
                }
            }
            if (err == 0) {
                fd_ = fd;
            } else {
                why = std::strerror(err);
                ::close(fd);
            }
        }
        ::freeaddrinfo(list);
        return fd_ >= 0 ? "" : why;
    }
    bool send_all(const void* data, std::size_t size) {
        const auto* p = static_cast<const char*>(data);
        while (size > 0) {
            const ssize_t n = ::send(fd_, p, size, MSG_NOSIGNAL);
            if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
                pollfd w{fd_, POLLOUT, 0};
                ::poll(&w, 1, 1000);
                continue;
            }
            if (n <= 0) {
                return false;
            }
            p += n;
            size -= static_cast<std::size_t>(n);
        }
        return true;
    }
    /// Appends what arrives within `timeout_ms` to `buffer`; false once the peer has closed.
    bool receive(std::string& buffer, int timeout_ms) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, timeout_ms) <= 0) {
            return true;
        }
        char chunk[16384];
        const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
        if (n > 0) {
            buffer.append(chunk, static_cast<std::size_t>(n));
            return true;
        }
        return n < 0 && (errno == EAGAIN || errno == EINTR);
    }

private:
    int fd_ = -1;
};

template <typename Pointer>
bool send_message(Connection& c, Pointer& message) {
    message->SetDeviceName("zstarctl");
    message->Pack();
    return c.send_all(message->GetPackPointer(), static_cast<std::size_t>(message->GetPackSize()));
}

struct DeviceStats {
    std::uint64_t count = 0;
    double first = 0;
    double last = 0;
    double last_print = -1e300;
};

std::string fixed(double v, int precision) {
    std::ostringstream s;
    s << std::fixed << std::setprecision(precision) << v;
    return s.str();
}

}  // namespace

int run_igtl_check(const IgtlCheckOptions& options, Io& io) {
    Connection connection;
    const std::string where = options.host + ":" + std::to_string(options.port);
    if (const std::string why =
            connection.open(options.host, options.port, options.connect_timeout_s);
        !why.empty()) {
        io.err << "igtl-check: cannot connect to " << where << ": " << why << "\n";
        if (why.find("refused") != std::string::npos) {
            io.err << "  nothing listens there: is zstard running with --igtl-port " << options.port
                   << " (or [igtl] port, or zstard-igtl.socket)?\n";
        }
        return 1;
    }
    io.out << "igtl-check: connected to " << where << "\n";
    if (options.requests) {
        auto get_status = ::igtl::GetStatusMessage::New();
        auto get_capability = ::igtl::GetCapabilityMessage::New();
        send_message(connection, get_status);
        send_message(connection, get_capability);
    }
    if (options.tdata_ms) {
        auto start = ::igtl::StartTrackingDataMessage::New();
        start->SetResolution(*options.tdata_ms);
        start->SetCoordinateName("Reference");
        send_message(connection, start);
    }

    std::map<std::pair<std::string, std::string>, DeviceStats> seen;  // (type, device)
    std::uint64_t messages = 0;
    std::uint64_t crc_errors = 0;
    std::optional<int> last_status;
    std::string last_status_text;
    double worst_age = 0;
    double sum_age = 0;
    std::uint64_t aged = 0;
    std::string buffer;
    bool open = true;
    std::string broken;
    const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(options.duration_s));
    while (open && Clock::now() < end && !io.stop_requested()) {
        open = connection.receive(buffer, 100);
        while (buffer.size() >= kHeaderSize) {
            igtl_header raw;
            std::memcpy(&raw, buffer.data(), kHeaderSize);
            igtl_header_convert_byte_order(&raw);
            if (raw.body_size > kMaxBody) {
                broken = "a message announces a body of " + std::to_string(raw.body_size) +
                         " bytes: the peer does not speak OpenIGTLink";
                open = false;
                break;
            }
            const std::size_t total = kHeaderSize + static_cast<std::size_t>(raw.body_size);
            if (buffer.size() < total) {
                break;
            }
            auto header = ::igtl::MessageHeader::New();
            header->InitPack();
            std::memcpy(header->GetPackPointer(), buffer.data(), kHeaderSize);
            header->Unpack();
            const std::string type = header->GetDeviceType();
            const std::string device = header->GetDeviceName();
            igtlUint32 sec = 0;
            igtlUint32 frac = 0;
            header->GetTimeStamp(&sec, &frac);
            const double ts = static_cast<double>(sec) + static_cast<double>(frac) / 4294967296.0;
            const double now = wall_now();
            ++messages;
            DeviceStats& st = seen[{type, device}];
            if (st.count++ == 0) {
                st.first = now;
            }
            st.last = now;
            const bool print = !options.quiet;
            std::ostringstream line;
            line << "  " << std::left << std::setw(10) << type << " " << std::setw(21) << device;

            auto unpack = [&](auto message) {
                message->SetMessageHeader(header);
                message->AllocatePack();
                std::memcpy(message->GetPackBodyPointer(),
                            buffer.data() + kHeaderSize,
                            static_cast<std::size_t>(raw.body_size));
                const int r = message->Unpack(1);
                if ((r & ::igtl::MessageHeader::UNPACK_BODY) == 0) {
                    ++crc_errors;
                    line << " (CRC error)";
                    return decltype(message){};
                }
                return message;
            };
            bool periodic = false;
            if (type == "TRANSFORM") {
                periodic = true;
                if (auto m = unpack(::igtl::TransformMessage::New())) {
                    ::igtl::Matrix4x4 mat;
                    m->GetMatrix(mat);
                    line << " [" << fixed(mat[0][3], 2) << " " << fixed(mat[1][3], 2) << " "
                         << fixed(mat[2][3], 2) << "] mm";
                }
                if (ts > 0) {
                    const double age = now - ts;
                    worst_age = std::max(worst_age, std::abs(age));
                    sum_age += age;
                    ++aged;
                }
            } else if (type == "TDATA") {
                periodic = true;
                if (auto m = unpack(::igtl::TrackingDataMessage::New())) {
                    const int n = m->GetNumberOfTrackingDataElements();
                    line << " " << n << " tool(s)";
                    for (int i = 0; i < n; ++i) {
                        ::igtl::TrackingDataElement::Pointer e;
                        m->GetTrackingDataElement(i, e);
                        float p[3] = {0, 0, 0};
                        e->GetPosition(p);
                        line << "  " << e->GetName() << " [" << fixed(p[0], 2) << " "
                             << fixed(p[1], 2) << " " << fixed(p[2], 2) << "] mm";
                    }
                }
            } else if (type == "STATUS") {
                if (auto m = unpack(::igtl::StatusMessage::New())) {
                    last_status = m->GetCode();
                    last_status_text = m->GetStatusString();
                    line << " " << status_name(m->GetCode()) << " (" << m->GetCode() << ") "
                         << m->GetStatusString();
                }
            } else if (type == "STRING") {
                if (auto m = unpack(::igtl::StringMessage::New())) {
                    std::string text = m->GetString();
                    if (text.size() > 160) {
                        text = text.substr(0, 157) + "...";
                    }
                    line << " " << text;
                }
            } else if (type == "CAPABILITY") {
                // Through the library's C layer: CapabilityMessage::UnpackBody() (1.11) never
                // frees what it allocates.
                std::string body =
                    buffer.substr(kHeaderSize, static_cast<std::size_t>(raw.body_size));
                auto* bytes = reinterpret_cast<unsigned char*>(body.data());
                igtl_capability_info info;
                igtl_capability_init_info(&info);
                if (crc64(bytes, body.size(), crc64(nullptr, 0, 0ULL)) != raw.crc) {
                    ++crc_errors;
                    line << " (CRC error)";
                } else if (igtl_capability_unpack(bytes, &info, body.size()) != 0) {
                    for (igtlUint32 i = 0; i < info.ntypes; ++i) {
                        line << " " << reinterpret_cast<const char*>(info.typenames[i]);
                    }
                }
                igtl_capability_free_info(&info);
            } else if (type == "RTS_TDATA") {
                if (auto m = unpack(::igtl::RTSTrackingDataMessage::New())) {
                    line << (m->GetStatus() == 0 ? " started/stopped" : " refused");
                }
            } else {
                line << " " << raw.body_size << " body bytes (not shown)";
            }
            // Tracking messages come at up to 120 Hz: print a few per second, count them all.
            if (print && (!periodic || now - st.last_print >= 1.0 / options.print_rate_hz)) {
                st.last_print = now;
                io.out << line.str() << "\n";
            }
            buffer.erase(0, total);
        }
    }
    if (!open && broken.empty() && Clock::now() < end && !io.stop_requested()) {
        broken = "the server closed the connection";
    }

    io.out << "summary: " << messages << " message(s) in " << fixed(options.duration_s, 1)
           << " s\n";
    for (const auto& [key, st] : seen) {
        const double span = st.last - st.first;
        io.out << "  " << std::left << std::setw(10) << key.first << " " << std::setw(21)
               << key.second << " x" << st.count;
        if (st.count > 2 && span > 0) {
            io.out << "  (" << fixed(static_cast<double>(st.count - 1) / span, 1) << "/s)";
        }
        io.out << "\n";
    }
    if (aged > 0) {
        io.out << "  time stamps: " << fixed(1000.0 * sum_age / static_cast<double>(aged), 1)
               << " ms behind this host's clock on average (worst " << fixed(1000.0 * worst_age, 1)
               << " ms)\n";
    }
    if (crc_errors > 0) {
        io.out << "  " << crc_errors << " message(s) failed their CRC check\n";
    }
    if (!broken.empty()) {
        io.out << "verdict: FAIL: " << broken << "\n";
        return 3;
    }
    if (messages == 0) {
        io.out << "verdict: FAIL: connected, but nothing arrived in "
               << fixed(options.duration_s, 1) << " s\n";
        return 3;
    }
    if (last_status && *last_status != 1) {
        io.out << "verdict: the server answers, but its status is " << status_name(*last_status)
               << " (" << last_status_text << "): check the receiver (zstarctl devices)\n";
        return 4;
    }
    io.out << "verdict: OK: in 3D Slicer, OpenIGTLinkIF > new connector, type Client, host "
           << options.host << ", port " << options.port << "\n";
    return 0;
}

}  // namespace zstar::ctl
