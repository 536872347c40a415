// OpenIGTLink encoders, decoded back with Debian's OpenIGTLink 1.11 (never with our own code):
// igtl::MessageHeader::Unpack, then the matching igtl::*Message with SetMessageHeader,
// AllocatePack, the body copied in and Unpack(1), which checks the CRC.
#include "zstar/igtl/messages.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <igtlCapabilityMessage.h>
#include <igtlMessageHeader.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_capability.h>
#include <igtl_header.h>
#include <igtl_util.h>

#include <gtest/gtest.h>

namespace zstar::igtl {
namespace {

constexpr Timestamp kTs{1700000000U, 0x80000000U};

std::uint64_t be64(const std::string& wire, std::size_t at) {
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < 8; ++i) {
        v = (v << 8U) | static_cast<unsigned char>(wire[at + i]);
    }
    return v;
}

::igtl::MessageHeader::Pointer unpack_header(const std::string& wire) {
    auto header = ::igtl::MessageHeader::New();
    header->InitPack();
    EXPECT_GE(wire.size(), kHeaderSize);
    if (wire.size() >= kHeaderSize) {
        std::memcpy(header->GetPackPointer(), wire.data(), kHeaderSize);
    }
    EXPECT_TRUE((header->Unpack() & ::igtl::MessageHeader::UNPACK_HEADER) != 0);
    return header;
}

/// Decodes `wire` as the library's `Message` with the CRC checked; `unpacked` tells whether the
/// library accepted the body.
template <typename Message>
typename Message::Pointer decode(const std::string& wire, bool& unpacked) {
    auto header = unpack_header(wire);
    auto message = Message::New();
    unpacked = false;
    // SetMessageHeader refuses a header whose type is not the class's.
    if (message->SetMessageHeader(header) != 1) {
        ADD_FAILURE() << "type '" << header->GetDeviceType() << "' refused";
        return message;
    }
    message->AllocatePack();
    const auto body = static_cast<std::size_t>(message->GetPackBodySize());
    EXPECT_EQ(wire.size(), kHeaderSize + body) << "body size field != bytes sent";
    if (wire.size() != kHeaderSize + body) {
        return message;
    }
    std::memcpy(message->GetPackBodyPointer(), wire.data() + kHeaderSize, body);
    unpacked = (message->Unpack(1) & ::igtl::MessageHeader::UNPACK_BODY) != 0;
    return message;
}

template <typename Message>
typename Message::Pointer decode(const std::string& wire) {
    bool unpacked = false;
    auto message = decode<Message>(wire, unpacked);
    EXPECT_TRUE(unpacked) << "library rejected the body (CRC?)";
    return message;
}

/// Compares long strings without printing them.
void expect_same_text(const std::string& got, const std::string& want) {
    EXPECT_EQ(got.size(), want.size());
    EXPECT_TRUE(got == want) << "text differs (first " << std::min(got.size(), want.size())
                             << " bytes compared)";
}

void expect_header(::igtl::MessageBase* m,
                   const std::string& type,
                   const std::string& device,
                   Timestamp ts) {
    EXPECT_STREQ(m->GetDeviceType(), type.c_str());
    EXPECT_STREQ(m->GetDeviceName(), device.c_str());
    unsigned sec = 0;
    unsigned frac = 0;
    m->GetTimeStamp(&sec, &frac);
    EXPECT_EQ(sec, ts.sec);
    EXPECT_EQ(frac, ts.frac);
}

Pose rotated_pose() {
    // 30 degrees about z, then translated; every translation is exact in float.
    const double c = std::cos(std::numbers::pi / 6);
    const double s = std::sin(std::numbers::pi / 6);
    Pose p;
    p.rotation = {{{c, -s, 0}, {s, c, 0}, {0, 0, 1}}};
    p.translation_mm = {123.5, -42.25, 1000.125};
    return p;
}

void expect_matrix(const ::igtl::Matrix4x4& m, const Pose& pose) {
    for (std::size_t r = 0; r < 3; ++r) {
        for (std::size_t c = 0; c < 3; ++c) {
            EXPECT_NEAR(m[r][c], pose.rotation[r][c], 1e-6) << r << "," << c;
        }
        EXPECT_EQ(static_cast<double>(m[r][3]), pose.translation_mm[r]) << "translation " << r;
    }
    EXPECT_EQ(m[3][0], 0.0F);
    EXPECT_EQ(m[3][1], 0.0F);
    EXPECT_EQ(m[3][2], 0.0F);
    EXPECT_EQ(m[3][3], 1.0F);
}

// --- time stamps -------------------------------------------------------------------------------

TEST(TimestampTest, SecondsRoundTripWithinANanosecond) {
    for (const double t :
         {0.5, 1.0, 1.25e-3, 12345.678901234, 1700000000.123456789, 4294967294.999999}) {
        const Timestamp ts = to_timestamp(t);
        EXPECT_NEAR(to_seconds(ts), t, 1e-9) << t;
        EXPECT_EQ(ts.sec, static_cast<std::uint32_t>(std::floor(t))) << t;
    }
}

TEST(TimestampTest, FractionIsABinaryFraction) {
    EXPECT_EQ(to_timestamp(10.5).frac, 0x80000000U);
    EXPECT_EQ(to_timestamp(10.25).frac, 0x40000000U);
    EXPECT_EQ(to_timestamp(10.0).frac, 0U);
    EXPECT_DOUBLE_EQ(to_seconds({7U, 0xC0000000U}), 7.75);
    // A time stamp survives to_seconds and back while the double resolves 2^-32 s.
    const Timestamp small{3U, 0x12345678U};
    const Timestamp back = to_timestamp(to_seconds(small));
    EXPECT_EQ(back.sec, small.sec);
    EXPECT_EQ(back.frac, small.frac);
}

TEST(TimestampTest, OutOfRangeIsClamped) {
    EXPECT_EQ(to_timestamp(-1.0).sec, 0U);
    EXPECT_EQ(to_timestamp(-1.0).frac, 0U);
    EXPECT_EQ(to_timestamp(0.0).sec, 0U);
    EXPECT_EQ(to_timestamp(std::numeric_limits<double>::quiet_NaN()).sec, 0U);
    EXPECT_EQ(to_timestamp(std::numeric_limits<double>::quiet_NaN()).frac, 0U);
    const Timestamp top = to_timestamp(1e12);
    EXPECT_EQ(top.sec, 0xFFFFFFFFU);
    EXPECT_EQ(top.frac, 0xFFFFFFFFU);
    EXPECT_EQ(to_timestamp(std::numeric_limits<double>::infinity()).sec, 0xFFFFFFFFU);
}

TEST(TimestampTest, LibraryReadsTheTimeStampBack) {
    const Timestamp ts = to_timestamp(1700000000.25);
    auto m = decode<::igtl::TransformMessage>(encode_transform("T", Pose{}, ts));
    unsigned sec = 0;
    unsigned frac = 0;
    m->GetTimeStamp(&sec, &frac);
    EXPECT_EQ(sec, 1700000000U);
    EXPECT_EQ(frac, 0x40000000U);
    EXPECT_NEAR(to_seconds({sec, frac}), 1700000000.25, 1e-9);
}

// --- header fields -----------------------------------------------------------------------------

TEST(HeaderTest, WireHeaderIsVersion1BigEndianWithTheBodySize) {
    const std::string wire = encode_transform("Tool", Pose{}, kTs);
    ASSERT_EQ(wire.size(), kHeaderSize + 48);
    EXPECT_EQ(static_cast<unsigned char>(wire[0]), 0);
    EXPECT_EQ(static_cast<unsigned char>(wire[1]), 1);
    EXPECT_EQ(be64(wire, 34), (std::uint64_t{kTs.sec} << 32U) | kTs.frac);
    EXPECT_EQ(be64(wire, 42), 48U);
}

TEST(HeaderTest, DeviceNamesLongerThanTheFieldAreCutTo20) {
    const std::string name20 = "ABCDEFGHIJKLMNOPQRST";
    auto m = decode<::igtl::TransformMessage>(encode_transform(name20 + "UVWXYZ", Pose{}, kTs));
    EXPECT_STREQ(m->GetDeviceName(), name20.c_str());
    // Exactly 20 fills the field, with no NUL, and reads back whole.
    const std::string wire = encode_transform(name20, Pose{}, kTs);
    EXPECT_EQ(wire.substr(14, 20), name20);
    EXPECT_STREQ(decode<::igtl::TransformMessage>(wire)->GetDeviceName(), name20.c_str());
    // Shorter names are NUL-padded.
    const std::string shortw = encode_transform("abc", Pose{}, kTs);
    EXPECT_EQ(shortw.substr(14, 20), std::string("abc") + std::string(17, '\0'));
}

TEST(HeaderTest, TypeNameOf) {
    EXPECT_EQ(type_name_of(encode_transform("d", Pose{}, kTs)), "TRANSFORM");
    EXPECT_EQ(type_name_of(encode_string("d", "x", kTs)), "STRING");
    EXPECT_EQ(type_name_of(encode_status("d", Status{}, kTs)), "STATUS");
    EXPECT_EQ(type_name_of(encode_tdata("d", {}, kTs)), "TDATA");
    EXPECT_EQ(type_name_of(encode_rts_tdata("d", true, kTs)), "RTS_TDATA");
    EXPECT_EQ(type_name_of(encode_capability("d", server_capabilities(), kTs)), "CAPABILITY");
    EXPECT_EQ(type_name_of(""), "");
    EXPECT_EQ(type_name_of(std::string(kHeaderSize - 1, 'A')), "");
    // A type name filling all 12 bytes has no NUL.
    std::string full(kHeaderSize, '\0');
    full.replace(2, 12, "ABCDEFGHIJKL");
    full[14] = 'Z';  // the device name right after it is not part of the type
    EXPECT_EQ(type_name_of(full), "ABCDEFGHIJKL");
}

TEST(HeaderTest, ValidDeviceName) {
    EXPECT_TRUE(valid_device_name("a"));
    EXPECT_TRUE(valid_device_name("Pointer0ToReference"));
    EXPECT_TRUE(valid_device_name("ABCDEFGHIJKLMNOPQRST"));  // 20
    EXPECT_TRUE(valid_device_name("!~{}[]_-.:/01234567"));   // punctuation: printable
    EXPECT_FALSE(valid_device_name(""));
    EXPECT_FALSE(valid_device_name("ABCDEFGHIJKLMNOPQRSTU"));  // 21
    EXPECT_FALSE(valid_device_name("has space"));
    EXPECT_FALSE(valid_device_name("tab\there"));
    EXPECT_FALSE(valid_device_name(std::string("nul\0x", 5)));
    EXPECT_FALSE(valid_device_name("del\x7F"));
    EXPECT_FALSE(valid_device_name("caf\xC3\xA9"));  // UTF-8 is not ASCII
    EXPECT_FALSE(valid_device_name("\n"));
}

// --- TRANSFORM ---------------------------------------------------------------------------------

TEST(TransformTest, LibraryDecodesMatrixDeviceAndTime) {
    const Pose pose = rotated_pose();
    auto m = decode<::igtl::TransformMessage>(encode_transform("PointerToReference", pose, kTs));
    expect_header(m, "TRANSFORM", "PointerToReference", kTs);
    ::igtl::Matrix4x4 mat;
    m->GetMatrix(mat);
    expect_matrix(mat, pose);
    float p[3];
    m->GetPosition(p);
    EXPECT_EQ(p[0], 123.5F);
    EXPECT_EQ(p[1], -42.25F);
    EXPECT_EQ(p[2], 1000.125F);
}

TEST(TransformTest, IdentityByDefault) {
    auto m = decode<::igtl::TransformMessage>(encode_transform("T", Pose{}, kTs));
    ::igtl::Matrix4x4 mat;
    m->GetMatrix(mat);
    expect_matrix(mat, Pose{});
}

TEST(TransformTest, CorruptBodyFailsTheLibrarysCrcCheck) {
    std::string wire = encode_transform("T", rotated_pose(), kTs);
    wire[kHeaderSize + 5] = static_cast<char>(wire[kHeaderSize + 5] ^ 0x01);
    bool unpacked = true;
    decode<::igtl::TransformMessage>(wire, unpacked);
    EXPECT_FALSE(unpacked) << "Unpack(1) must check the CRC";
}

// --- STRING ------------------------------------------------------------------------------------

TEST(StringTest, AsciiIsEncoding3) {
    auto m = decode<::igtl::StringMessage>(encode_string("Stroke", "stroke 3 done", kTs));
    expect_header(m, "STRING", "Stroke", kTs);
    EXPECT_EQ(std::string(m->GetString()), "stroke 3 done");
    EXPECT_EQ(m->GetEncoding(), 3);
}

TEST(StringTest, NonAsciiIsUtf8Encoding106) {
    const std::string text =
        "Gr\xC3\xBC\xC3\x9F"
        "e \xE2\x86\x92 \xF0\x9F\x96\x8A";
    auto m = decode<::igtl::StringMessage>(encode_string("Stroke", text, kTs));
    EXPECT_EQ(std::string(m->GetString()), text);
    EXPECT_EQ(m->GetEncoding(), 106);
}

TEST(StringTest, EmptyString) {
    auto m = decode<::igtl::StringMessage>(encode_string("S", "", kTs));
    EXPECT_EQ(std::string(m->GetString()), "");
    EXPECT_EQ(m->GetEncoding(), 3);
}

TEST(StringTest, LongerThan65535IsCut) {
    const std::string text(70000, 'x');
    const std::string wire = encode_string("S", text, kTs);
    EXPECT_EQ(wire.size(), kHeaderSize + 4 + kMaxStringBytes);
    auto m = decode<::igtl::StringMessage>(wire);
    expect_same_text(m->GetString(), std::string(kMaxStringBytes, 'x'));
    // Exactly the limit is kept whole.
    auto exact =
        decode<::igtl::StringMessage>(encode_string("S", std::string(kMaxStringBytes, 'y'), kTs));
    EXPECT_EQ(std::string(exact->GetString()).size(), kMaxStringBytes);
}

TEST(StringTest, CutNeverSplitsAUtf8Character) {
    // 65534 ASCII bytes, then a 2-byte character across the limit: it is dropped whole.
    const std::string two = std::string(kMaxStringBytes - 1, 'a') + "\xC3\xA9" + "tail";
    auto m2 = decode<::igtl::StringMessage>(encode_string("S", two, kTs));
    expect_same_text(m2->GetString(), std::string(kMaxStringBytes - 1, 'a'));
    // Only ASCII is left, so it is sent as US-ASCII.
    EXPECT_EQ(m2->GetEncoding(), 3);

    // A 4-byte character whose last byte would be cut.
    const std::string pen = "\xF0\x9F\x96\x8A";
    const std::string four = std::string(kMaxStringBytes - 3, 'b') + pen + "z";
    auto m4 = decode<::igtl::StringMessage>(encode_string("S", four, kTs));
    expect_same_text(m4->GetString(), std::string(kMaxStringBytes - 3, 'b'));

    // A character that ends exactly at the limit is kept.
    const std::string fits = std::string(kMaxStringBytes - 4, 'c') + pen + "z";
    auto mf = decode<::igtl::StringMessage>(encode_string("S", fits, kTs));
    expect_same_text(mf->GetString(), std::string(kMaxStringBytes - 4, 'c') + pen);
    EXPECT_EQ(mf->GetEncoding(), 106);

    // Not UTF-8 at all (a long run of continuation bytes): cut at the limit.
    const std::string junk(70000, '\x80');
    auto mj = decode<::igtl::StringMessage>(encode_string("S", junk, kTs));
    EXPECT_EQ(std::string(mj->GetString()).size(), kMaxStringBytes);
}

// --- STATUS ------------------------------------------------------------------------------------

TEST(StatusTest, LibraryDecodesCodeNameAndMessage) {
    const Status st{StatusCode::NotReady, "NOT_READY", "receiver not ready: no USB device"};
    auto m = decode<::igtl::StatusMessage>(encode_status("Status", st, kTs));
    expect_header(m, "STATUS", "Status", kTs);
    EXPECT_EQ(m->GetCode(), 13);
    EXPECT_EQ(m->GetSubCode(), 0);
    EXPECT_STREQ(m->GetErrorName(), "NOT_READY");
    EXPECT_STREQ(m->GetStatusString(), "receiver not ready: no USB device");
}

TEST(StatusTest, EveryCode) {
    const std::vector<std::pair<StatusCode, int>> codes{{StatusCode::Ok, 1},
                                                        {StatusCode::NotFound, 4},
                                                        {StatusCode::TimeOut, 7},
                                                        {StatusCode::NotReady, 13},
                                                        {StatusCode::NotPresent, 16},
                                                        {StatusCode::ShutDown, 19}};
    for (const auto& [code, value] : codes) {
        auto m = decode<::igtl::StatusMessage>(encode_status("S", Status{code, "", "m"}, kTs));
        EXPECT_EQ(m->GetCode(), value);
        EXPECT_STREQ(m->GetErrorName(), "");
        EXPECT_STREQ(m->GetStatusString(), "m");
    }
}

TEST(StatusTest, ErrorNameIsCutTo19SoTheFieldKeepsItsNul) {
    // The library's StatusMessage reader needs a NUL inside the 20-byte field.
    const std::string wire =
        encode_status("S", Status{StatusCode::TimeOut, "ABCDEFGHIJKLMNOPQRSTUVWXYZ", ""}, kTs);
    // Body: code (2), subcode (8), error name (20), message + NUL.
    ASSERT_EQ(wire.size(), kHeaderSize + 30 + 1);
    EXPECT_EQ(wire.substr(kHeaderSize + 10, 20), std::string("ABCDEFGHIJKLMNOPQRS") + '\0');
    EXPECT_EQ(wire.back(), '\0');
    auto m = decode<::igtl::StatusMessage>(wire);
    EXPECT_EQ(m->GetCode(), 7);
    EXPECT_STREQ(m->GetErrorName(), "ABCDEFGHIJKLMNOPQRS");
    EXPECT_STREQ(m->GetStatusString(), "");
    // 19 characters are kept whole.
    auto m19 = decode<::igtl::StatusMessage>(
        encode_status("S", Status{StatusCode::NotFound, "ABCDEFGHIJKLMNOPQRS", "x"}, kTs));
    EXPECT_STREQ(m19->GetErrorName(), "ABCDEFGHIJKLMNOPQRS");
}

// --- TDATA -------------------------------------------------------------------------------------

TEST(TdataTest, LibraryDecodesEveryElement) {
    Pose second = rotated_pose();
    second.translation_mm = {-1.5, 2.0, -300.75};
    const std::vector<Tool> tools{{"Pointer0ToReference", rotated_pose()},
                                  {"Pointer1ToReference", second},
                                  {"Pointer2", Pose{}}};
    const std::string wire = encode_tdata("Tracker", tools, kTs);
    EXPECT_EQ(wire.size(), kHeaderSize + 70 * tools.size());
    auto m = decode<::igtl::TrackingDataMessage>(wire);
    expect_header(m, "TDATA", "Tracker", kTs);
    ASSERT_EQ(m->GetNumberOfTrackingDataElements(), 3);
    for (int i = 0; i < 3; ++i) {
        ::igtl::TrackingDataElement::Pointer e;
        m->GetTrackingDataElement(i, e);
        const Tool& tool = tools[static_cast<std::size_t>(i)];
        EXPECT_STREQ(e->GetName(), tool.name.c_str());
        EXPECT_EQ(e->GetType(), ::igtl::TrackingDataElement::TYPE_6D);
        ::igtl::Matrix4x4 mat;
        e->GetMatrix(mat);
        expect_matrix(mat, tool.pose);
    }
}

TEST(TdataTest, ReservedByteIsZeroAndOutputDeterministic) {
    // The library never writes the byte after each element's type; it must not carry heap
    // garbage (and the CRC over it) to the wire.
    const std::vector<Tool> tools{{"A", rotated_pose()}, {"B", Pose{}}};
    const std::string wire = encode_tdata("Tracker", tools, kTs);
    ASSERT_EQ(wire.size(), kHeaderSize + 140);
    EXPECT_EQ(static_cast<unsigned char>(wire[kHeaderSize + 21]), 0);
    EXPECT_EQ(static_cast<unsigned char>(wire[kHeaderSize + 70 + 21]), 0);
    for (int i = 0; i < 20; ++i) {
        // Fresh heap each time: the same input gives the same bytes.
        const std::vector<std::string> noise(50, std::string(200, static_cast<char>(0xA5 + i)));
        EXPECT_EQ(encode_tdata("Tracker", tools, kTs), wire);
    }
}

TEST(TdataTest, NoTools) {
    const std::string wire = encode_tdata("Tracker", {}, kTs);
    EXPECT_EQ(wire.size(), kHeaderSize);
    EXPECT_EQ(be64(wire, 42), 0U);
    EXPECT_EQ(type_name_of(wire), "TDATA");
}

TEST(TdataTest, ToolNamesAreCutTo19OnTheWireSoThatTheLibraryReadsThem) {
    const std::string wire =
        encode_tdata("Tracker", {{"ABCDEFGHIJKLMNOPQRSTUVWXYZ", Pose{}}, {"xy", Pose{}}}, kTs);
    ASSERT_EQ(wire.size(), kHeaderSize + 140);
    // Element: name (20), type (1), reserved (1), 12 floats.
    EXPECT_EQ(wire.substr(kHeaderSize, 20), std::string("ABCDEFGHIJKLMNOPQRS") + '\0');
    EXPECT_EQ(static_cast<unsigned char>(wire[kHeaderSize + 20]), 2);  // TYPE_6D
    EXPECT_EQ(wire.substr(kHeaderSize + 70, 20), std::string("xy") + std::string(18, '\0'));
    // The library's reader (1.11 and 3.x) needs a NUL within the field: with the cut, every
    // name reads back, the longest as its first 19 characters.
    auto m = decode<::igtl::TrackingDataMessage>(wire);
    ASSERT_EQ(m->GetNumberOfTrackingDataElements(), 2);
    ::igtl::TrackingDataElement::Pointer e;
    m->GetTrackingDataElement(0, e);
    EXPECT_STREQ(e->GetName(), "ABCDEFGHIJKLMNOPQRS");
    m->GetTrackingDataElement(1, e);
    EXPECT_STREQ(e->GetName(), "xy");
    auto m20 = decode<::igtl::TrackingDataMessage>(
        encode_tdata("Tracker", {{"Pointer10ToReference", Pose{}}}, kTs));
    m20->GetTrackingDataElement(0, e);
    EXPECT_STREQ(e->GetName(), "Pointer10ToReferenc");
    auto m19 = decode<::igtl::TrackingDataMessage>(
        encode_tdata("Tracker", {{"Pointer9ToReference", Pose{}}}, kTs));
    m19->GetTrackingDataElement(0, e);
    EXPECT_STREQ(e->GetName(), "Pointer9ToReference");
}

// --- RTS_TDATA ---------------------------------------------------------------------------------

TEST(RtsTdataTest, StatusOkAndError) {
    auto ok = decode<::igtl::RTSTrackingDataMessage>(encode_rts_tdata("Tracker", true, kTs));
    expect_header(ok, "RTS_TDATA", "Tracker", kTs);
    EXPECT_EQ(ok->GetStatus(), ::igtl::RTSTrackingDataMessage::STATUS_SUCCESS);
    auto bad = decode<::igtl::RTSTrackingDataMessage>(encode_rts_tdata("Tracker", false, kTs));
    EXPECT_EQ(bad->GetStatus(), ::igtl::RTSTrackingDataMessage::STATUS_ERROR);
    EXPECT_EQ(encode_rts_tdata("Tracker", true, kTs).size(), kHeaderSize + 1);
}

// --- CAPABILITY --------------------------------------------------------------------------------

/// The type names of a CAPABILITY message, read by the library's C layer (CRC checked):
/// CapabilityMessage::UnpackBody() of 1.11 never frees what it allocates, which LeakSanitizer
/// reports, so the C++ class is not used to read it.
std::vector<std::string> capability_types(const std::string& wire) {
    igtl_header h;
    std::memcpy(&h, wire.data(), kHeaderSize);
    igtl_header_convert_byte_order(&h);
    // Copied out: the header struct is packed, its fields may not be bound to references.
    const std::uint64_t body_size = h.body_size;
    const std::uint64_t header_crc = h.crc;
    EXPECT_EQ(body_size, wire.size() - kHeaderSize);
    std::string body = wire.substr(kHeaderSize);
    auto* bytes = reinterpret_cast<unsigned char*>(body.data());
    EXPECT_EQ(crc64(bytes, body.size(), crc64(nullptr, 0, 0ULL)), header_crc);
    igtl_capability_info info;
    igtl_capability_init_info(&info);
    std::vector<std::string> types;
    if (igtl_capability_unpack(bytes, &info, body.size()) != 0) {
        for (igtl_uint32 i = 0; i < info.ntypes; ++i) {
            types.emplace_back(reinterpret_cast<const char*>(info.typenames[i]));
        }
    }
    igtl_capability_free_info(&info);
    return types;
}

TEST(CapabilityTest, LibraryReadsServerCapabilities) {
    const std::string wire = encode_capability("zstard", server_capabilities(), kTs);
    EXPECT_EQ(wire.size(), kHeaderSize + 12 * server_capabilities().size());
    EXPECT_EQ(type_name_of(wire), "CAPABILITY");
    EXPECT_EQ(capability_types(wire), server_capabilities());
}

TEST(CapabilityTest, ServerCapabilitiesListsWhatZstardSendsAndAnswers) {
    const std::vector<std::string> expected{"TRANSFORM",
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
    EXPECT_EQ(server_capabilities(), expected);
    for (const auto& t : server_capabilities()) {
        EXPECT_LE(t.size(), kTypeNameSize) << t;
    }
}

TEST(CapabilityTest, NamesAreNulPaddedAndCutTo12) {
    const std::string wire = encode_capability("d", {"TDATA", "ABCDEFGHIJKLMNOP", "X"}, kTs);
    ASSERT_EQ(wire.size(), kHeaderSize + 36);
    // Every byte after a name's end is NUL (the library copies 12 bytes from each name).
    EXPECT_EQ(wire.substr(kHeaderSize, 12), std::string("TDATA") + std::string(7, '\0'));
    EXPECT_EQ(wire.substr(kHeaderSize + 12, 12), "ABCDEFGHIJKL");
    EXPECT_EQ(wire.substr(kHeaderSize + 24, 12), std::string("X") + std::string(11, '\0'));
    EXPECT_EQ(capability_types(wire), (std::vector<std::string>{"TDATA", "ABCDEFGHIJKL", "X"}));
    // Output is deterministic.
    EXPECT_EQ(wire, encode_capability("d", {"TDATA", "ABCDEFGHIJKLMNOP", "X"}, kTs));
}

}  // namespace
}  // namespace zstar::igtl
