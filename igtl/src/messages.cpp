// Message packing through Debian's OpenIGTLink (1.11): each function fills one library message
// object, packs it (header, body, CRC) and copies the bytes out.
#include "zstar/igtl/messages.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <igtlCapabilityMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_header.h>

namespace zstar::igtl {
namespace {

/// The library keeps std::string names and cuts them to the field when packing; cut here too
/// so that what a caller reads back (GetDeviceName) matches the wire.
std::string field(std::string_view s, std::size_t size) {
    return std::string(s.substr(0, std::min(s.size(), size)));
}

template <typename MessagePointer>
std::string pack(MessagePointer& message, std::string_view device, Timestamp ts) {
    const std::string name = field(device, kDeviceNameSize);
    message->SetDeviceName(name.c_str());
    message->SetTimeStamp(ts.sec, ts.frac);
    message->Pack();
    return std::string(static_cast<const char*>(message->GetPackPointer()),
                       static_cast<std::size_t>(message->GetPackSize()));
}

void to_matrix(const Pose& pose, ::igtl::Matrix4x4& m) {
    for (std::size_t r = 0; r < 3; ++r) {
        for (std::size_t c = 0; c < 3; ++c) {
            m[r][c] = static_cast<float>(pose.rotation[r][c]);
        }
        m[r][3] = static_cast<float>(pose.translation_mm[r]);
    }
    m[3][0] = m[3][1] = m[3][2] = 0.0F;
    m[3][3] = 1.0F;
}

bool is_ascii(std::string_view text) noexcept {
    return std::all_of(
        text.begin(), text.end(), [](char c) { return static_cast<unsigned char>(c) < 0x80U; });
}

}  // namespace

Timestamp to_timestamp(double unix_seconds) noexcept {
    if (!(unix_seconds > 0)) {  // NaN and negatives: the epoch
        return {};
    }
    constexpr double kMax = 4294967295.0;
    if (unix_seconds >= kMax) {
        return {0xFFFFFFFFU, 0xFFFFFFFFU};
    }
    const double whole = std::floor(unix_seconds);
    const double frac = std::min((unix_seconds - whole) * 4294967296.0, kMax);
    return {static_cast<std::uint32_t>(whole), static_cast<std::uint32_t>(frac)};
}

double to_seconds(Timestamp ts) noexcept {
    return static_cast<double>(ts.sec) + static_cast<double>(ts.frac) / 4294967296.0;
}

bool valid_device_name(std::string_view name) noexcept {
    return !name.empty() && name.size() <= kDeviceNameSize &&
           std::all_of(name.begin(), name.end(), [](char c) { return c > 0x20 && c < 0x7F; });
}

std::string encode_transform(std::string_view device, const Pose& pose, Timestamp ts) {
    auto message = ::igtl::TransformMessage::New();
    ::igtl::Matrix4x4 m;
    to_matrix(pose, m);
    message->SetMatrix(m);
    return pack(message, device, ts);
}

std::string encode_string(std::string_view device, std::string_view text, Timestamp ts) {
    auto message = ::igtl::StringMessage::New();
    std::string body(text.substr(0, std::min(text.size(), kMaxStringBytes)));
    constexpr igtlUint16 kUsAscii = 3;
    constexpr igtlUint16 kUtf8 = 106;
    message->SetEncoding(is_ascii(body) ? kUsAscii : kUtf8);
    message->SetString(body);
    return pack(message, device, ts);
}

std::string encode_status(std::string_view device, const Status& status, Timestamp ts) {
    auto message = ::igtl::StatusMessage::New();
    message->SetCode(static_cast<int>(status.code));
    message->SetSubCode(0);
    // The error name is a 20-byte field; the library copies at most that much.
    const std::string name = field(status.error_name, kDeviceNameSize);
    message->SetErrorName(name.c_str());
    message->SetStatusString(status.message.c_str());
    return pack(message, device, ts);
}

std::string encode_tdata(std::string_view device, const std::vector<Tool>& tools, Timestamp ts) {
    auto message = ::igtl::TrackingDataMessage::New();
    for (const Tool& tool : tools) {
        auto element = ::igtl::TrackingDataElement::New();
        const std::string name = field(tool.name, kDeviceNameSize);
        element->SetName(name.c_str());
        element->SetType(::igtl::TrackingDataElement::TYPE_6D);
        ::igtl::Matrix4x4 m;
        to_matrix(tool.pose, m);
        element->SetMatrix(m);
        message->AddTrackingDataElement(element);
    }
    return pack(message, device, ts);
}

std::string encode_rts_tdata(std::string_view device, bool ok, Timestamp ts) {
    auto message = ::igtl::RTSTrackingDataMessage::New();
    message->SetStatus(ok ? 0 : 1);
    return pack(message, device, ts);
}

std::string encode_capability(std::string_view device,
                              const std::vector<std::string>& types,
                              Timestamp ts) {
    auto message = ::igtl::CapabilityMessage::New();
    std::vector<std::string> cut;
    cut.reserve(types.size());
    for (const auto& t : types) {
        cut.push_back(field(t, kTypeNameSize));
    }
    message->SetTypes(cut);
    return pack(message, device, ts);
}

const std::vector<std::string>& server_capabilities() {
    static const std::vector<std::string> kTypes{"TRANSFORM",
                                                 "TDATA",
                                                 "STRING",
                                                 "STATUS",
                                                 "CAPABILITY",
                                                 "RTS_TDATA",
                                                 "GET_STATUS",
                                                 "GET_TRANS",
                                                 "GET_CAPABIL",
                                                 "STT_TDATA",
                                                 "STP_TDATA"};
    return kTypes;
}

std::string type_name_of(std::string_view message) {
    if (message.size() < kHeaderSize) {
        return {};
    }
    // version (2 bytes), then the type name field.
    std::string_view name = message.substr(2, kTypeNameSize);
    return std::string(name.substr(0, std::min(name.find('\0'), name.size())));
}

}  // namespace zstar::igtl
