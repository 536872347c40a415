// Message packing through Debian's OpenIGTLink (1.11): each function fills one library message
// object, packs it (header, body, CRC) and copies the bytes out.
#include "zstar/igtl/messages.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <utility>

#include <igtlCapabilityMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_capability.h>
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
    // Zero the pack before the library fills it: it never writes some bytes (TDATA's reserved
    // byte after each element's type), which would otherwise carry uninitialised heap memory to
    // the wire and into the CRC. Pack() keeps a buffer that already has the right size.
    message->AllocatePack();
    std::memset(message->GetPackPointer(), 0, static_cast<std::size_t>(message->GetPackSize()));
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

/// The first `max` bytes of `text`, moved back to the start of a UTF-8 sequence so that a cut
/// never leaves half a character (at most 3 bytes back: further continuation bytes are not
/// UTF-8 anyway).
std::string_view cut_utf8(std::string_view text, std::size_t max) noexcept {
    if (text.size() <= max) {
        return text;
    }
    std::size_t cut = max;
    const auto continuation = [&](std::size_t i) {
        return (static_cast<unsigned char>(text[i]) & 0xC0U) == 0x80U;
    };
    for (int back = 0; back < 3 && cut > 0 && continuation(cut); ++back) {
        --cut;
    }
    return text.substr(0, continuation(cut) ? max : cut);
}

/// CapabilityMessage::PackBody() of OpenIGTLink 1.11 allocates an igtl_capability_info and
/// never frees it (231 bytes per message for zstard's 11 types): every GET_CAPABIL answered
/// would grow the daemon for good. The same packing through the library's C layer, freed.
class CapabilityPacker : public ::igtl::CapabilityMessage {
public:
    using Self = CapabilityPacker;
    using Pointer = ::igtl::SmartPointer<Self>;
    igtlNewMacro(CapabilityPacker);

protected:
    CapabilityPacker() = default;
    ~CapabilityPacker() override = default;

    int PackBody() override {
        AllocatePack();
        if (m_TypeNames.empty()) {
            return 1;
        }
        igtl_capability_info info;
        igtl_capability_init_info(&info);
        if (igtl_capability_alloc_info(&info, static_cast<int>(m_TypeNames.size())) == 0) {
            return 0;
        }
        for (std::size_t i = 0; i < m_TypeNames.size(); ++i) {
            // Each name is padded to the field by encode_capability().
            std::memcpy(info.typenames[i], m_TypeNames[i].c_str(), IGTL_HEADER_TYPE_SIZE);
        }
        igtl_capability_pack(&info, m_Body);
        igtl_capability_free_info(&info);
        return 1;
    }
};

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

std::string expand_device_name(const std::string& pattern, unsigned sensor) {
    std::string name = pattern;
    const std::string key = "{sensor}";
    for (auto at = name.find(key); at != std::string::npos; at = name.find(key, at)) {
        const std::string index = std::to_string(sensor);
        name.replace(at, key.size(), index);
        at += index.size();
    }
    if (!valid_device_name(name)) {
        throw std::invalid_argument("OpenIGTLink device name '" + name + "' (from '" + pattern +
                                    "') must be 1-20 printable ASCII characters without spaces");
    }
    return name;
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
    std::string body(cut_utf8(text, kMaxStringBytes));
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
    // The error name is a 20-byte field, but the library's reader (StatusMessage::UnpackBody,
    // 1.11 and 3.x) needs a NUL inside it: GetErrorName() of a name filling all 20 bytes reads
    // past the field. At most 19 characters are sent.
    const std::string name = field(status.error_name, kDeviceNameSize - 1);
    message->SetErrorName(name.c_str());
    message->SetStatusString(status.message.c_str());
    return pack(message, device, ts);
}

std::string encode_tdata(std::string_view device, const std::vector<Tool>& tools, Timestamp ts) {
    auto message = ::igtl::TrackingDataMessage::New();
    for (const Tool& tool : tools) {
        auto element = ::igtl::TrackingDataElement::New();
        // 19, not 20: the library's TDATA reader needs a NUL inside the 20-byte name field (a
        // full field reads back empty). "Pointer10ToReference" therefore arrives in TDATA as
        // "Pointer10ToReferenc"; its TRANSFORM keeps the whole name.
        const std::string name = field(tool.name, kDeviceNameSize - 1);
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
    auto message = CapabilityPacker::New();
    // The library memcpy()s 12 bytes from each name's c_str() whatever its length, so a short
    // name would put the bytes after its NUL (uninitialised) on the wire: pad each to 12 NULs.
    std::vector<std::string> cut;
    cut.reserve(types.size());
    for (const auto& t : types) {
        std::string name = field(t, kTypeNameSize);
        name.resize(kTypeNameSize, '\0');
        cut.push_back(std::move(name));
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
