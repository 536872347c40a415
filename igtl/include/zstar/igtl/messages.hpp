// OpenIGTLink messages that a tracker sends (TRANSFORM, TDATA, STRING, STATUS, CAPABILITY,
// RTS_TDATA), packed by Debian's OpenIGTLink library into complete wire messages (58-byte header
// + body, CRC set). Plain data in, bytes out: no sockets, no clock.
//
// Units: millimetres for translations (every OpenIGTLink tracker sends mm); rotations are
// orthonormal 3x3 matrices, tool to reference; time stamps are host wall-clock seconds.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace zstar::igtl {

/// The standard's default port (3D Slicer's OpenIGTLinkIF uses it too).
inline constexpr std::uint16_t kDefaultPort = 18944;
/// Header fields: the message type name and the device name, without a NUL.
inline constexpr std::size_t kTypeNameSize = 12;
inline constexpr std::size_t kDeviceNameSize = 20;
inline constexpr std::size_t kHeaderSize = 58;
/// A STRING body carries at most this many bytes (16-bit length field).
inline constexpr std::size_t kMaxStringBytes = 65535;

/// OpenIGTLink time stamp: seconds and a 32-bit binary fraction since the Unix epoch.
struct Timestamp {
    std::uint32_t sec = 0;
    std::uint32_t frac = 0;
};
/// From Unix seconds (clamped to the representable range).
[[nodiscard]] Timestamp to_timestamp(double unix_seconds) noexcept;
[[nodiscard]] double to_seconds(Timestamp ts) noexcept;

/// A rigid transform from the tool to the reference frame.
struct Pose {
    std::array<std::array<double, 3>, 3> rotation{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
    std::array<double, 3> translation_mm{};
};

/// Codes of a STATUS message (the standard's list; the ones zstard sends).
enum class StatusCode : std::uint16_t {
    Ok = 1,
    NotFound = 4,
    TimeOut = 7,
    NotReady = 13,
    NotPresent = 16,
    ShutDown = 19,
};

struct Status {
    StatusCode code = StatusCode::Ok;
    std::string error_name;  ///< short name, at most 19 characters are sent ("" when OK)
    std::string message;     ///< free text
};

struct Tool {
    /// Device name of the tool. TDATA sends at most 19 characters of it: the TDATA reader of
    /// OpenIGTLink 1.11 (and 3.x) cannot read an element name that fills all 20 bytes (no NUL)
    /// and returns an empty name.
    std::string name;
    Pose pose;
};

/// True if `name` fits a header's device-name field: 1-20 printable ASCII characters.
[[nodiscard]] bool valid_device_name(std::string_view name) noexcept;

/// `pattern` with every "{sensor}" replaced by the sensor index (a configured name such as
/// "Pointer{sensor}ToReference"). Throws std::invalid_argument, saying why, if the result is not
/// a valid device name.
[[nodiscard]] std::string expand_device_name(const std::string& pattern, unsigned sensor);

/// Each function returns one complete message. Names longer than the field are cut (callers
/// validate configured names with valid_device_name()).
[[nodiscard]] std::string encode_transform(std::string_view device, const Pose& pose, Timestamp ts);
/// Text is sent as US-ASCII (MIBenum 3) when it is, as UTF-8 (106) otherwise; longer than
/// kMaxStringBytes is cut there (moved back to the start of a UTF-8 character, never mid-way).
[[nodiscard]] std::string encode_string(std::string_view device,
                                        std::string_view text,
                                        Timestamp ts);
[[nodiscard]] std::string encode_status(std::string_view device,
                                        const Status& status,
                                        Timestamp ts);
/// TDATA: one 6D element per tool.
[[nodiscard]] std::string encode_tdata(std::string_view device,
                                       const std::vector<Tool>& tools,
                                       Timestamp ts);
/// RTS_TDATA: the answer to STT_TDATA / STP_TDATA (ok: status 0 in the body).
[[nodiscard]] std::string encode_rts_tdata(std::string_view device, bool ok, Timestamp ts);
[[nodiscard]] std::string encode_capability(std::string_view device,
                                            const std::vector<std::string>& types,
                                            Timestamp ts);

/// The message types zstard sends and answers (the body of its CAPABILITY message).
[[nodiscard]] const std::vector<std::string>& server_capabilities();

/// The message type name in an encoded message's header (for logs and tests).
[[nodiscard]] std::string type_name_of(std::string_view message);

}  // namespace zstar::igtl
