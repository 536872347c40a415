// RequestReader: every request type, built with Debian's OpenIGTLink 1.11 message classes, fed
// whole, byte by byte and in random splits; hostile headers (huge sizes, wrong CRC, short bodies,
// version 0, unterminated and non-printable names) built by hand with the library's C layer
// (igtl_header_convert_byte_order, crc64); random bytes.
#include "zstar/igtl/request_reader.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <igtlCapabilityMessage.h>
#include <igtlStatusMessage.h>
#include <igtlStringMessage.h>
#include <igtlTrackingDataMessage.h>
#include <igtlTransformMessage.h>
#include <igtl_header.h>
#include <igtl_util.h>
#include <malloc.h>

#include <gtest/gtest.h>

namespace zstar::igtl {
namespace {

// --- building input ----------------------------------------------------------------------------

template <typename Pointer>
std::string packed(Pointer& message, const char* device) {
    message->SetDeviceName(device);
    message->SetTimeStamp(1700000000U, 0U);
    message->Pack();
    return std::string(static_cast<const char*>(message->GetPackPointer()),
                       static_cast<std::size_t>(message->GetPackSize()));
}

std::string get_status(const char* device = "Client") {
    auto m = ::igtl::GetStatusMessage::New();
    return packed(m, device);
}
std::string get_trans(const char* device = "Pointer0ToReference") {
    auto m = ::igtl::GetTransformMessage::New();
    return packed(m, device);
}
std::string get_capability(const char* device = "Client") {
    auto m = ::igtl::GetCapabilityMessage::New();
    return packed(m, device);
}
std::string stt_tdata(int resolution_ms = 50, const char* device = "Tracker") {
    auto m = ::igtl::StartTrackingDataMessage::New();
    m->SetResolution(resolution_ms);
    m->SetCoordinateName("Patient");
    return packed(m, device);
}
std::string stp_tdata(const char* device = "Tracker") {
    auto m = ::igtl::StopTrackingDataMessage::New();
    return packed(m, device);
}

std::uint64_t crc_of(std::string_view body) {
    std::vector<unsigned char> bytes(body.begin(), body.end());
    return crc64(bytes.data(), bytes.size(), crc64(nullptr, 0, 0ULL));
}

/// A message written field by field: any type, version, size and CRC.
struct Raw {
    std::string type = "GET_STATUS";
    std::string device = "Client";
    std::string body;
    std::uint16_t version = 1;
    std::uint64_t body_size = std::numeric_limits<std::uint64_t>::max();  // max: body.size()
    bool bad_crc = false;

    [[nodiscard]] std::string header() const {
        igtl_header h{};
        h.version = version;
        std::memcpy(h.name, type.data(), std::min(type.size(), sizeof h.name));
        std::memcpy(h.device_name, device.data(), std::min(device.size(), sizeof h.device_name));
        h.timestamp = 0;
        h.body_size =
            body_size == std::numeric_limits<std::uint64_t>::max() ? body.size() : body_size;
        h.crc = crc_of(body) ^ (bad_crc ? 1U : 0U);
        igtl_header_convert_byte_order(&h);
        std::string out(sizeof h, '\0');
        std::memcpy(out.data(), &h, sizeof h);
        return out;
    }
    [[nodiscard]] std::string wire() const { return header() + body; }

    Raw& with_type(std::string t) {
        type = std::move(t);
        return *this;
    }
    Raw& with_device(std::string d) {
        device = std::move(d);
        return *this;
    }
    Raw& with_body(std::string b) {
        body = std::move(b);
        return *this;
    }
    Raw& with_version(std::uint16_t v) {
        version = v;
        return *this;
    }
    Raw& with_body_size(std::uint64_t n) {
        body_size = n;
        return *this;
    }
    Raw& with_bad_crc() {
        bad_crc = true;
        return *this;
    }
};

/// Sets the 64-bit big-endian body size of a packed message's header.
std::string with_body_size(std::string wire, std::uint64_t size) {
    for (std::size_t i = 0; i < 8; ++i) {
        wire[42 + i] = static_cast<char>((size >> (56U - 8U * i)) & 0xFFU);
    }
    return wire;
}

// --- reading -----------------------------------------------------------------------------------

struct Event {
    bool error = false;
    ReadError code = ReadError::BadCrc;
    Request request;
    std::string detail;

    bool operator==(const Event& o) const {
        return error == o.error && (!error || code == o.code) && detail == o.detail &&
               request.type == o.request.type && request.type_name == o.request.type_name &&
               request.device_name == o.request.device_name &&
               request.header_version == o.request.header_version &&
               request.body_size == o.request.body_size &&
               request.resolution_ms == o.request.resolution_ms;
    }
};

class Recorder : public RequestVisitor {
public:
    void on_request(const Request& request) override { events.push_back({false, {}, request, ""}); }
    void on_error(ReadError error, std::string_view detail) override {
        events.push_back({true, error, {}, std::string(detail)});
    }

    [[nodiscard]] std::vector<Request> requests() const {
        std::vector<Request> out;
        for (const auto& e : events) {
            if (!e.error) {
                out.push_back(e.request);
            }
        }
        return out;
    }
    [[nodiscard]] std::vector<ReadError> errors() const {
        std::vector<ReadError> out;
        for (const auto& e : events) {
            if (e.error) {
                out.push_back(e.code);
            }
        }
        return out;
    }

    std::vector<Event> events;
};

std::span<const std::uint8_t> bytes_of(std::string_view s) {
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): chars as bytes
    return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

bool feed(RequestReader& reader, std::string_view s, RequestVisitor& v) {
    return reader.feed(bytes_of(s), v);
}

void expect_stats_add_up(const RequestReader& reader) {
    const ReaderStats& s = reader.stats();
    // Between messages every message seen is a request, a skip or an error.
    if (reader.pending_bytes() == 0) {
        EXPECT_EQ(s.messages, s.requests + s.skipped + s.errors);
    } else {
        EXPECT_LE(s.requests + s.skipped + s.errors, s.messages);
        EXPECT_LE(s.messages, s.requests + s.skipped + s.errors + 1);
    }
}

/// Feeds `s` in chunks from `sizes` (cycled); returns the events.
Recorder read_in_chunks(std::string_view s,
                        const std::vector<std::size_t>& sizes,
                        ReaderLimits limits = {}) {
    RequestReader reader(limits);
    Recorder rec;
    std::size_t k = 0;
    for (std::size_t pos = 0; pos < s.size(); ++k) {
        const std::size_t n = std::min(sizes[k % sizes.size()], s.size() - pos);
        feed(reader, s.substr(pos, n), rec);
        pos += n;
        EXPECT_LE(reader.pending_bytes(), limits.max_body_bytes + kHeaderSize);
    }
    expect_stats_add_up(reader);
    return rec;
}

Recorder read_whole(std::string_view s, ReaderLimits limits = {}) {
    RequestReader reader(limits);
    Recorder rec;
    feed(reader, s, rec);
    expect_stats_add_up(reader);
    return rec;
}

std::string all_five() {
    return get_status() + get_trans() + get_capability() + stt_tdata(50) + stp_tdata();
}

bool printable_ascii(std::string_view s) {
    return std::all_of(s.begin(), s.end(), [](char c) { return c >= 0x20 && c < 0x7F; });
}

std::size_t heap_in_use() {
    const struct mallinfo2 mi = mallinfo2();
    return mi.uordblks + mi.hblkhd;
}

// --- each request ------------------------------------------------------------------------------

TEST(RequestReaderTest, EachRequestTypeIsRecognised) {
    struct Case {
        std::string wire;
        RequestType type;
        const char* type_name;
        const char* device;
    };
    const std::vector<Case> cases{
        {get_status("Client"), RequestType::GetStatus, "GET_STATUS", "Client"},
        {get_trans("Pointer0ToReference"),
         RequestType::GetTransform,
         "GET_TRANS",
         "Pointer0ToReference"},
        {get_trans(""), RequestType::GetTransform, "GET_TRANS", ""},
        {get_capability("Client"), RequestType::GetCapability, "GET_CAPABIL", "Client"},
        {stt_tdata(50, "Tracker"), RequestType::StartTracking, "STT_TDATA", "Tracker"},
        {stp_tdata("Tracker"), RequestType::StopTracking, "STP_TDATA", "Tracker"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.type_name);
        RequestReader reader;
        Recorder rec;
        EXPECT_TRUE(feed(reader, c.wire, rec));
        ASSERT_EQ(rec.events.size(), 1U);
        ASSERT_FALSE(rec.events[0].error);
        const Request& r = rec.events[0].request;
        EXPECT_EQ(r.type, c.type);
        EXPECT_EQ(r.type_name, c.type_name);
        EXPECT_EQ(r.device_name, c.device);
        EXPECT_EQ(r.header_version, 1);
        EXPECT_EQ(r.body_size, c.wire.size() - kHeaderSize);
        EXPECT_EQ(r.resolution_ms, c.type == RequestType::StartTracking ? 50 : 0);
        EXPECT_EQ(reader.pending_bytes(), 0U);
        EXPECT_FALSE(reader.failed());
        EXPECT_EQ(reader.stats().messages, 1U);
        EXPECT_EQ(reader.stats().requests, 1U);
        EXPECT_EQ(reader.stats().errors, 0U);
        EXPECT_EQ(reader.stats().skipped, 0U);
    }
}

TEST(RequestReaderTest, SttTdataBodyIsTheLibrarys36Bytes) {
    const std::string wire = stt_tdata(50);
    EXPECT_EQ(wire.size(), kHeaderSize + 36);
    const auto reqs =
        read_whole(wire + stt_tdata(0) + stt_tdata(-7) + stt_tdata(100000)).requests();
    ASSERT_EQ(reqs.size(), 4U);
    EXPECT_EQ(reqs[0].resolution_ms, 50);
    EXPECT_EQ(reqs[1].resolution_ms, 0);
    EXPECT_EQ(reqs[2].resolution_ms, -7);
    EXPECT_EQ(reqs[3].resolution_ms, 100000);
}

TEST(RequestReaderTest, LongFormsOfCutTypeNames) {
    const auto reqs =
        read_whole(Raw().with_type("GET_TRANSFOR").wire() + Raw().with_type("GET_CAPABILI").wire())
            .requests();
    ASSERT_EQ(reqs.size(), 2U);
    EXPECT_EQ(reqs[0].type, RequestType::GetTransform);
    EXPECT_EQ(reqs[0].type_name, "GET_TRANSFOR");
    EXPECT_EQ(reqs[1].type, RequestType::GetCapability);
}

TEST(RequestReaderTest, LaterHeaderVersionsAreReadWithTheDefaultResolution) {
    // Version 2 puts an extended header before the STT_TDATA struct; zstard does not parse it.
    std::string body = stt_tdata(50).substr(kHeaderSize);
    const auto rec =
        read_whole(Raw().with_type("STT_TDATA").with_body(body).with_version(2).wire());
    const auto reqs = rec.requests();
    ASSERT_EQ(reqs.size(), 1U);
    EXPECT_EQ(reqs[0].header_version, 2);
    EXPECT_EQ(reqs[0].resolution_ms, 0);
}

// --- chunking ----------------------------------------------------------------------------------

TEST(RequestReaderTest, WholeByteByByteAndRandomSplitsGiveTheSameRequests) {
    const std::string unknown = Raw().with_type("IMAGE").with_body(std::string(300, 'i')).wire();
    const std::string stream = all_five() + unknown + all_five() +
                               Raw()
                                   .with_type("STT_TDATA")
                                   .with_body(stt_tdata().substr(kHeaderSize))
                                   .with_bad_crc()
                                   .wire() +
                               get_status("Last");
    const Recorder whole = read_whole(stream);
    EXPECT_EQ(whole.requests().size(), 11U);
    EXPECT_EQ(whole.errors(), std::vector<ReadError>{ReadError::BadCrc});

    EXPECT_EQ(read_in_chunks(stream, {1}).events, whole.events) << "byte by byte";
    EXPECT_EQ(read_in_chunks(stream, {57, 1, 58, 59}).events, whole.events);
    std::mt19937 rng(20240601U);
    for (int round = 0; round < 50; ++round) {
        std::vector<std::size_t> sizes(17);
        for (auto& n : sizes) {
            n = std::uniform_int_distribution<std::size_t>(1, 130)(rng);
        }
        ASSERT_EQ(read_in_chunks(stream, sizes).events, whole.events) << "round " << round;
    }
}

TEST(RequestReaderTest, SeveralMessagesInOneBuffer) {
    RequestReader reader;
    Recorder rec;
    EXPECT_TRUE(feed(reader, all_five() + get_trans("Pointer3ToReference"), rec));
    const auto reqs = rec.requests();
    ASSERT_EQ(reqs.size(), 6U);
    EXPECT_EQ(reqs[0].type, RequestType::GetStatus);
    EXPECT_EQ(reqs[1].type, RequestType::GetTransform);
    EXPECT_EQ(reqs[2].type, RequestType::GetCapability);
    EXPECT_EQ(reqs[3].type, RequestType::StartTracking);
    EXPECT_EQ(reqs[3].resolution_ms, 50);
    EXPECT_EQ(reqs[4].type, RequestType::StopTracking);
    EXPECT_EQ(reqs[5].device_name, "Pointer3ToReference");
    EXPECT_EQ(reader.stats().messages, 6U);
    EXPECT_EQ(reader.stats().requests, 6U);
    EXPECT_EQ(reader.pending_bytes(), 0U);
}

TEST(RequestReaderTest, PendingBytesCountsAnUnfinishedMessage) {
    RequestReader reader;
    Recorder rec;
    const std::string stt = stt_tdata();
    feed(reader, stt.substr(0, 10), rec);
    EXPECT_EQ(reader.pending_bytes(), 10U);
    feed(reader, stt.substr(10, 60), rec);
    EXPECT_EQ(reader.pending_bytes(), 70U);
    EXPECT_TRUE(rec.events.empty());
    feed(reader, stt.substr(70), rec);
    EXPECT_EQ(reader.pending_bytes(), 0U);
    EXPECT_EQ(rec.requests().size(), 1U);
}

TEST(RequestReaderTest, TruncatedHeaderWaitsForTheRest) {
    RequestReader reader;
    Recorder rec;
    EXPECT_TRUE(feed(reader, get_status().substr(0, 57), rec));
    EXPECT_TRUE(rec.events.empty());
    EXPECT_EQ(reader.stats().messages, 0U);
    EXPECT_EQ(reader.pending_bytes(), 57U);
}

TEST(RequestReaderTest, EmptyFeed) {
    RequestReader reader;
    Recorder rec;
    EXPECT_TRUE(reader.feed({}, rec));
    EXPECT_TRUE(rec.events.empty());
    EXPECT_EQ(reader.pending_bytes(), 0U);
}

// --- skipping ----------------------------------------------------------------------------------

TEST(RequestReaderTest, UnknownTypeWithA10kBodyIsSkipped) {
    const std::string unknown =
        Raw().with_type("VENDOR_X").with_device("Dev").with_body(std::string(10000, '\x5A')).wire();
    // A STRING (a type zstard sends, never answers) built with the library, too.
    auto s = ::igtl::StringMessage::New();
    std::string text(10000, 's');
    s->SetString(text);
    const std::string string_msg = packed(s, "Client");

    RequestReader reader;
    Recorder rec;
    // Byte by byte: the skipped body is never held.
    for (const char c : unknown + string_msg) {
        feed(reader, std::string_view(&c, 1), rec);
        EXPECT_LE(reader.pending_bytes(), kHeaderSize);
    }
    EXPECT_TRUE(feed(reader, get_status("After"), rec));
    ASSERT_EQ(rec.events.size(), 1U);
    EXPECT_EQ(rec.events[0].request.type, RequestType::GetStatus);
    EXPECT_EQ(rec.events[0].request.device_name, "After");
    EXPECT_EQ(reader.stats().messages, 3U);
    EXPECT_EQ(reader.stats().skipped, 2U);
    EXPECT_EQ(reader.stats().requests, 1U);
    EXPECT_EQ(reader.stats().errors, 0U);
    EXPECT_EQ(reader.stats().bytes_skipped, 10000U + 10004U);
}

TEST(RequestReaderTest, UnknownTypeWithoutBody) {
    const auto rec = read_whole(Raw().with_type("TRANSFORM").wire() + get_status());
    EXPECT_EQ(rec.requests().size(), 1U);
    EXPECT_TRUE(rec.errors().empty());
}

TEST(RequestReaderTest, ALargeSkipIsNotAllocated) {
    // Just under max_skip_bytes (16 MiB): read past, never held.
    const std::uint64_t size = (16ULL << 20U) - 1;
    const std::string header = Raw().with_type("IMAGE").with_body_size(size).header();
    RequestReader reader;
    Recorder rec;
    const std::size_t before = heap_in_use();
    EXPECT_TRUE(feed(reader, header + std::string(1000, 'x'), rec));
    EXPECT_LT(heap_in_use(), before + (64U << 10U));
    EXPECT_EQ(reader.pending_bytes(), kHeaderSize);
    const std::string rest(static_cast<std::size_t>(size) - 1000, 'x');
    EXPECT_TRUE(feed(reader, rest + get_status(), rec));
    EXPECT_EQ(rec.requests().size(), 1U);
    EXPECT_EQ(reader.stats().bytes_skipped, size);
}

TEST(RequestReaderTest, BodySizeOf2To63IsFatalWithoutAllocation) {
    struct Case {
        std::string wire;
        std::uint64_t size;
    };
    const std::vector<Case> cases{
        {with_body_size(get_status(), 1ULL << 63U), 1ULL << 63U},  // packed by the library
        {Raw().with_type("IMAGE").with_body_size(1ULL << 63U).header(), 1ULL << 63U},
        {Raw().with_type("STT_TDATA").with_body_size(~0ULL - 1).header(), ~0ULL - 1},
        {Raw().with_body_size((16ULL << 20U) + 1).header(), (16ULL << 20U) + 1}};
    for (const auto& [wire, size] : cases) {
        SCOPED_TRACE(size);
        RequestReader reader;
        Recorder rec;
        const std::size_t before = heap_in_use();
        EXPECT_FALSE(feed(reader, wire + get_status(), rec));
        EXPECT_LT(heap_in_use(), before + (64U << 10U));
        EXPECT_TRUE(reader.failed());
        EXPECT_EQ(reader.pending_bytes(), 0U);
        EXPECT_EQ(rec.errors(), std::vector<ReadError>{ReadError::SkipTooLarge});
        EXPECT_TRUE(is_fatal(ReadError::SkipTooLarge));
        EXPECT_NE(rec.events[0].detail.find("body " + std::to_string(size)), std::string::npos)
            << rec.events[0].detail;
        // Afterwards nothing is read.
        const ReaderStats stats = reader.stats();
        EXPECT_FALSE(feed(reader, get_status(), rec));
        EXPECT_FALSE(reader.feed({}, rec));
        EXPECT_EQ(rec.events.size(), 1U);
        EXPECT_EQ(reader.stats().messages, stats.messages);
        EXPECT_EQ(reader.stats().requests, 0U);
        EXPECT_EQ(reader.pending_bytes(), 0U);
    }
}

TEST(RequestReaderTest, MaxSkipBytesIsTheLimit) {
    const ReaderLimits limits{.max_body_bytes = 64, .max_skip_bytes = 100};
    const auto ok = read_whole(
        Raw().with_type("IMAGE").with_body(std::string(100, 'a')).wire() + get_status(), limits);
    EXPECT_EQ(ok.requests().size(), 1U);
    EXPECT_TRUE(ok.errors().empty());
    const auto bad = read_whole(
        Raw().with_type("IMAGE").with_body(std::string(101, 'a')).wire() + get_status(), limits);
    EXPECT_TRUE(bad.requests().empty());
    EXPECT_EQ(bad.errors(), std::vector<ReadError>{ReadError::SkipTooLarge});
}

// --- bad bodies --------------------------------------------------------------------------------

TEST(RequestReaderTest, WrongCrcOnSttTdataIsBadCrcAndRecoverable) {
    std::string bad = stt_tdata(50);
    bad[kHeaderSize + 1] = static_cast<char>(bad[kHeaderSize + 1] ^ 0x40);  // resolution byte
    RequestReader reader;
    Recorder rec;
    EXPECT_TRUE(feed(reader, bad, rec));
    EXPECT_EQ(rec.errors(), std::vector<ReadError>{ReadError::BadCrc});
    EXPECT_FALSE(is_fatal(ReadError::BadCrc));
    EXPECT_FALSE(reader.failed());
    EXPECT_EQ(reader.pending_bytes(), 0U);
    EXPECT_TRUE(feed(reader, stt_tdata(20) + get_status(), rec));
    const auto reqs = rec.requests();
    ASSERT_EQ(reqs.size(), 2U);
    EXPECT_EQ(reqs[0].type, RequestType::StartTracking);
    EXPECT_EQ(reqs[0].resolution_ms, 20);
    EXPECT_EQ(reqs[1].type, RequestType::GetStatus);
    EXPECT_EQ(reader.stats().errors, 1U);
    EXPECT_EQ(reader.stats().messages, 3U);
    // The CRC field itself wrong.
    const auto crc = read_whole(Raw()
                                    .with_type("STT_TDATA")
                                    .with_body(stt_tdata().substr(kHeaderSize))
                                    .with_bad_crc()
                                    .wire());
    EXPECT_EQ(crc.errors(), std::vector<ReadError>{ReadError::BadCrc});
}

TEST(RequestReaderTest, GetStatusWithABodyOverTheLimitIsSkipped) {
    const std::string big = Raw().with_body(std::string(4097, 'b')).wire();  // limit 4096
    RequestReader reader;
    Recorder rec;
    for (std::size_t pos = 0; pos < big.size(); pos += 100) {
        EXPECT_TRUE(feed(reader, std::string_view(big).substr(pos, 100), rec));
        EXPECT_LE(reader.pending_bytes(), kHeaderSize);
    }
    EXPECT_EQ(rec.errors(), std::vector<ReadError>{ReadError::BodyTooLarge});
    EXPECT_FALSE(is_fatal(ReadError::BodyTooLarge));
    EXPECT_TRUE(feed(reader, get_status("Next"), rec));
    ASSERT_EQ(rec.requests().size(), 1U);
    EXPECT_EQ(rec.requests()[0].device_name, "Next");
    EXPECT_EQ(reader.stats().bytes_skipped, 4097U);
    EXPECT_EQ(reader.stats().skipped, 0U);
    EXPECT_EQ(reader.stats().errors, 1U);
    EXPECT_EQ(reader.stats().messages, 2U);
    // At the limit, with its CRC right, the body is read (and ignored).
    const auto at = read_whole(Raw().with_body(std::string(4096, 'b')).wire());
    EXPECT_EQ(at.requests().size(), 1U);
    EXPECT_EQ(at.requests()[0].body_size, 4096U);
    EXPECT_TRUE(at.errors().empty());
}

TEST(RequestReaderTest, SttTdataWithATenByteBodyIsBadBody) {
    const std::string short_body = stt_tdata(50).substr(kHeaderSize, 10);
    const auto rec =
        read_whole(Raw().with_type("STT_TDATA").with_body(short_body).wire() + stp_tdata());
    EXPECT_EQ(rec.errors(), std::vector<ReadError>{ReadError::BadBody});
    EXPECT_FALSE(is_fatal(ReadError::BadBody));
    ASSERT_EQ(rec.requests().size(), 1U);
    EXPECT_EQ(rec.requests()[0].type, RequestType::StopTracking);
    // No body at all.
    EXPECT_EQ(read_whole(Raw().with_type("STT_TDATA").wire()).errors(),
              std::vector<ReadError>{ReadError::BadBody});
}

// --- header fields -----------------------------------------------------------------------------

TEST(RequestReaderTest, DeviceNameFillingAll20BytesHasNoNul) {
    const auto reqs = read_whole(get_trans("ABCDEFGHIJKLMNOPQRST")).requests();
    ASSERT_EQ(reqs.size(), 1U);
    EXPECT_EQ(reqs[0].device_name, "ABCDEFGHIJKLMNOPQRST");
    EXPECT_EQ(reqs[0].device_name.size(), 20U);
    // The name stops at the first NUL.
    const auto nul = read_whole(Raw().with_device(std::string("ab\0cd", 5)).wire()).requests();
    ASSERT_EQ(nul.size(), 1U);
    EXPECT_EQ(nul[0].device_name, "ab");
}

TEST(RequestReaderTest, HeaderVersion0IsFatal) {
    RequestReader reader;
    Recorder rec;
    EXPECT_FALSE(feed(reader, Raw().with_version(0).wire() + get_status(), rec));
    EXPECT_EQ(rec.errors(), std::vector<ReadError>{ReadError::BadVersion});
    EXPECT_TRUE(is_fatal(ReadError::BadVersion));
    EXPECT_TRUE(reader.failed());
    EXPECT_FALSE(feed(reader, get_status(), rec));
    EXPECT_EQ(rec.events.size(), 1U);
    EXPECT_EQ(reader.stats().messages, 1U);
    EXPECT_EQ(reader.stats().errors, 1U);
}

TEST(RequestReaderTest, NonPrintableNamesAreSanitised) {
    // A fatal error carries the names in its detail: printable only.
    const std::string type = "GET\x01ST\xFF\x7F\n";
    const auto rec =
        read_whole(Raw().with_type(type).with_device("dev\x1B[31m").with_version(0).wire());
    ASSERT_EQ(rec.events.size(), 1U);
    const std::string& detail = rec.events[0].detail;
    EXPECT_TRUE(printable_ascii(detail)) << detail;
    EXPECT_NE(detail.find("'GET?ST\?\?\?'"), std::string::npos) << detail;
    EXPECT_NE(detail.find("'dev?[31m'"), std::string::npos) << detail;
    // A known name with a stray byte is another type (skipped, never answered).
    const auto other = read_whole(Raw().with_type("GET_STATUS\x01").wire());
    EXPECT_TRUE(other.events.empty());
    // A request keeps its device name as sent, and the detail of an error shows it sanitised.
    const auto crc = read_whole(Raw()
                                    .with_type("STT_TDATA")
                                    .with_device("t\x01")
                                    .with_body("0123456789")
                                    .with_bad_crc()
                                    .wire());
    ASSERT_EQ(crc.events.size(), 1U);
    EXPECT_TRUE(printable_ascii(crc.events[0].detail)) << crc.events[0].detail;
    EXPECT_NE(crc.events[0].detail.find("'t?'"), std::string::npos) << crc.events[0].detail;
    const auto raw_name = read_whole(Raw().with_device("t\x01").wire()).requests();
    ASSERT_EQ(raw_name.size(), 1U);
    EXPECT_EQ(raw_name[0].device_name, "t\x01");
}

TEST(RequestReaderTest, ToStringNamesEveryError) {
    for (const ReadError e : {ReadError::BadCrc,
                              ReadError::BadBody,
                              ReadError::BodyTooLarge,
                              ReadError::BadVersion,
                              ReadError::SkipTooLarge}) {
        EXPECT_FALSE(to_string(e).empty());
        EXPECT_NE(to_string(e), "error");
    }
}

// --- random input ------------------------------------------------------------------------------

void expect_random_stream_ok(const std::string& data, ReaderLimits limits) {
    RequestReader reader(limits);
    Recorder rec;
    const std::size_t before = heap_in_use();
    std::mt19937 rng(7U);
    std::size_t fed = 0;
    bool ok = true;
    while (fed < data.size()) {
        const std::size_t n =
            std::min(std::uniform_int_distribution<std::size_t>(1, 5000)(rng), data.size() - fed);
        ok = feed(reader, std::string_view(data).substr(fed, n), rec);
        fed += n;
        ASSERT_LE(reader.pending_bytes(), limits.max_body_bytes + kHeaderSize);
        ASSERT_LT(heap_in_use(), before + (256U << 10U));
        if (!ok) {
            break;
        }
        expect_stats_add_up(reader);
    }
    // Ends with a fatal error, or all of it was consumed.
    if (ok) {
        EXPECT_EQ(fed, data.size());
        EXPECT_FALSE(reader.failed());
    } else {
        ASSERT_FALSE(rec.errors().empty());
        EXPECT_TRUE(is_fatal(rec.errors().back()));
        EXPECT_FALSE(feed(reader, get_status(), rec));
    }
    for (const Event& e : rec.events) {
        EXPECT_TRUE(printable_ascii(e.detail));
        EXPECT_TRUE(printable_ascii(e.request.type_name));
        EXPECT_LE(e.request.device_name.size(), kDeviceNameSize);
    }
}

TEST(RequestReaderTest, OneMebibyteOfRandomBytes) {
    std::mt19937 rng(12345U);
    std::string data(1U << 20U, '\0');
    for (char& c : data) {
        c = static_cast<char>(rng() & 0xFFU);
    }
    expect_random_stream_ok(data, ReaderLimits{});
    // Without the skip limit, random sizes are read past to the end.
    expect_random_stream_ok(
        data,
        ReaderLimits{.max_body_bytes = 4096,
                     .max_skip_bytes = std::numeric_limits<std::uint64_t>::max()});
}

TEST(RequestReaderTest, RandomMostlyValidStreamSplitsAlike) {
    // Headers with small sizes and answered types, some corrupted: splitting never changes what
    // is read, and the stats add up.
    std::mt19937 rng(99U);
    const std::vector<std::string> types{
        "GET_STATUS", "GET_TRANS", "GET_CAPABIL", "STT_TDATA", "STP_TDATA", "IMAGE", "STRING", ""};
    std::string stream;
    while (stream.size() < (1U << 20U)) {
        Raw r;
        r.type = types[rng() % types.size()];
        r.device = std::string(rng() % 21, static_cast<char>('A' + rng() % 26));
        r.body = std::string(rng() % 3 == 0 ? rng() % 5000 : rng() % 40, static_cast<char>(rng()));
        r.bad_crc = rng() % 10 == 0;
        r.version = static_cast<std::uint16_t>(1 + rng() % 2);
        stream += r.wire();
    }
    const ReaderLimits limits{.max_body_bytes = 1000, .max_skip_bytes = 1U << 20U};
    const Recorder whole = read_whole(stream, limits);
    // Every outcome occurs: requests, recoverable errors of each kind.
    EXPECT_GT(whole.requests().size(), 300U);
    const auto errors = whole.errors();
    for (const ReadError e : {ReadError::BadCrc, ReadError::BadBody, ReadError::BodyTooLarge}) {
        EXPECT_GT(std::count(errors.begin(), errors.end(), e), 10) << to_string(e);
    }
    EXPECT_EQ(read_in_chunks(stream, {1, 7, 58, 300, 4999, 2}, limits).events, whole.events);
}

}  // namespace
}  // namespace zstar::igtl
