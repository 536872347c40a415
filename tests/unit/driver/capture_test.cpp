// Capture files: round trip, raw fallback, truncation at every offset, hostile lengths, metadata.
#include "zstar/driver/capture.hpp"

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "zstar/driver/error.hpp"

namespace zstar::driver::capture_test {
namespace {

using std::chrono::nanoseconds;

std::vector<std::byte> to_bytes(std::string_view s) {
    std::vector<std::byte> out(s.size());
    std::transform(s.begin(), s.end(), out.begin(), [](char c) {
        return static_cast<std::byte>(static_cast<unsigned char>(c));
    });
    return out;
}

void put_le(std::vector<std::byte>& out, std::uint64_t value, std::size_t size) {
    for (std::size_t i = 0; i < size; ++i) {
        out.push_back(static_cast<std::byte>((value >> (8U * i)) & 0xFFU));
    }
}

/// Builds capture bytes by hand, independently of the writer, so the tests pin the format.
class CaptureBuilder {
public:
    explicit CaptureBuilder(std::string_view metadata = "",
                            std::uint16_t version = 1,
                            std::uint16_t reserved = 0) {
        const auto magic = to_bytes("ZSTARCAP");
        bytes_.insert(bytes_.end(), magic.begin(), magic.end());
        put_le(bytes_, version, 2);
        put_le(bytes_, reserved, 2);
        put_le(bytes_, metadata.size(), 4);
        const auto meta = to_bytes(metadata);
        bytes_.insert(bytes_.end(), meta.begin(), meta.end());
    }
    CaptureBuilder& record(std::uint8_t dir, std::uint64_t t_ns, std::string_view payload) {
        return record_with_length(dir, t_ns, payload.size(), payload);
    }
    CaptureBuilder& record_with_length(std::uint8_t dir,
                                       std::uint64_t t_ns,
                                       std::uint64_t length,
                                       std::string_view payload) {
        boundaries_.push_back(bytes_.size());
        bytes_.push_back(static_cast<std::byte>(dir));
        put_le(bytes_, t_ns, 8);
        put_le(bytes_, length, 4);
        const auto p = to_bytes(payload);
        bytes_.insert(bytes_.end(), p.begin(), p.end());
        return *this;
    }
    [[nodiscard]] const std::vector<std::byte>& bytes() const { return bytes_; }
    /// Offsets at which a record starts (plus the end): cutting there leaves a valid capture.
    [[nodiscard]] std::vector<std::size_t> boundaries() const {
        auto b = boundaries_;
        b.push_back(bytes_.size());
        return b;
    }

private:
    std::vector<std::byte> bytes_;
    std::vector<std::size_t> boundaries_;
};

/// Expects Capture::parse to throw BadCapture, with the file name and an offset in the message.
void expect_bad(std::span<const std::byte> bytes, const std::string& needle = {}) {
    try {
        (void)Capture::parse(bytes, "test.cap");
        ADD_FAILURE() << "parse accepted a malformed capture";
    } catch (const std::system_error& e) {
        EXPECT_EQ(e.code(), make_error_code(Errc::BadCapture)) << e.what();
        const std::string what = e.what();
        EXPECT_NE(what.find("test.cap"), std::string::npos) << what;
        EXPECT_NE(what.find("byte offset"), std::string::npos) << what;
        if (!needle.empty()) {
            EXPECT_NE(what.find(needle), std::string::npos) << what;
        }
    }
}

class TempDir {
public:
    TempDir() {
        static std::atomic<int> counter{0};
        path_ =
            std::filesystem::temp_directory_path() /
            ("zstar-capture-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
        std::filesystem::create_directories(path_);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path_, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    [[nodiscard]] std::string file(const std::string& name) const {
        return (path_ / name).string();
    }

private:
    std::filesystem::path path_;
};

void write_file(const std::string& path, std::span<const std::byte> bytes) {
    std::ofstream out(path, std::ios::binary);
    for (std::byte b : bytes) {
        out.put(static_cast<char>(std::to_integer<unsigned char>(b)));
    }
}

TEST(CaptureTest, WriterRoundTripsRecordsAndMetadata) {
    TempDir dir;
    const std::string path = dir.file("round.cap");
    const CaptureMetadata meta{{"device", "/dev/ttyACM0"},
                               {"firmware", "ZSTAR3 v1.0"},
                               {"rate_hz", "120"},
                               {"mode", "8bit"},
                               {"recorded", "2024-05-01T12:30:00+02:00"},
                               {"tool", "zstard 0.1.0 --record"},
                               {"notes", "3 strokes, button held; ümlaut"}};
    {
        CaptureWriter w;
        w.open(path, meta);
        ASSERT_TRUE(w.is_open());
        std::error_code ec;
        w.append(Direction::ToDevice, nanoseconds{0}, to_bytes("R"), ec);
        ASSERT_FALSE(ec) << ec.message();
        w.append(Direction::FromDevice, nanoseconds{1'500'000}, to_bytes("N"), ec);
        ASSERT_FALSE(ec);
        w.append(Direction::FromDevice, nanoseconds{2'000'000}, {}, ec);
        ASSERT_FALSE(ec);
        const std::vector<std::byte> all = [] {
            std::vector<std::byte> v(256);
            for (std::size_t i = 0; i < v.size(); ++i) {
                v[i] = static_cast<std::byte>(i);
            }
            return v;
        }();
        w.append(Direction::FromDevice, nanoseconds{INT64_MAX}, all, ec);
        ASSERT_FALSE(ec);
        w.flush();
    }
    const Capture c = Capture::load(path);
    EXPECT_FALSE(c.raw);
    EXPECT_EQ(c.version, 1);
    EXPECT_EQ(c.metadata, meta);
    ASSERT_EQ(c.records.size(), 4U);
    EXPECT_EQ(c.records[0].direction, Direction::ToDevice);
    EXPECT_EQ(c.records[0].time, nanoseconds{0});
    EXPECT_EQ(c.records[0].bytes, to_bytes("R"));
    EXPECT_EQ(c.records[1].direction, Direction::FromDevice);
    EXPECT_EQ(c.records[1].time, nanoseconds{1'500'000});
    EXPECT_TRUE(c.records[2].bytes.empty());
    EXPECT_EQ(c.records[3].time, nanoseconds{INT64_MAX});
    ASSERT_EQ(c.records[3].bytes.size(), 256U);
    EXPECT_EQ(c.records[3].bytes[255], std::byte{0xFF});
    const auto dev = c.device_bytes();
    ASSERT_EQ(dev.size(), 1U + 256U);
    EXPECT_EQ(dev[0], std::byte{'N'});
}

TEST(CaptureTest, WriterOutputIsTheDocumentedLayout) {
    TempDir dir;
    const std::string path = dir.file("layout.cap");
    {
        CaptureWriter w;
        w.open(path, {{"k", "v"}});
        std::error_code ec;
        w.append(Direction::ToDevice, nanoseconds{0x0102030405060708}, to_bytes("AB"), ec);
        ASSERT_FALSE(ec);
    }
    std::ifstream in(path, std::ios::binary);
    const std::vector<char> got((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
    std::vector<std::byte> got_bytes(got.size());
    std::transform(got.begin(), got.end(), got_bytes.begin(), [](char c) {
        return static_cast<std::byte>(static_cast<unsigned char>(c));
    });
    CaptureBuilder expected("k: v\n");
    expected.record(1, 0x0102030405060708, "AB");
    EXPECT_EQ(got_bytes, expected.bytes());
}

TEST(CaptureTest, WriterOpenFailureThrowsWithPath) {
    CaptureWriter w;
    const std::string path = "/nonexistent-dir-zstar/x.cap";
    try {
        w.open(path, {});
        FAIL() << "open succeeded";
    } catch (const std::system_error& e) {
        EXPECT_EQ(e.code(), std::errc::no_such_file_or_directory);
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("directory /nonexistent-dir-zstar does not exist"),
                  std::string::npos)
            << e.what();
    }
    EXPECT_FALSE(w.is_open());
}

TEST(CaptureTest, WriterRejectsMetadataThatWouldNotRoundTrip) {
    TempDir dir;
    CaptureWriter w;
    EXPECT_THROW(w.open(dir.file("a.cap"), {{"bad:key", "x"}}), std::invalid_argument);
    EXPECT_THROW(w.open(dir.file("b.cap"), {{"notes", "two\nlines"}}), std::invalid_argument);
    EXPECT_THROW(w.open(dir.file("c.cap"), {{"", "x"}}), std::invalid_argument);
    EXPECT_THROW(w.open(dir.file("d.cap"), {{"notes", " padded"}}), std::invalid_argument);
    EXPECT_THROW(w.open(dir.file("e.cap"), {{"notes", "\xff"}}), std::invalid_argument);
    EXPECT_FALSE(std::filesystem::exists(dir.file("a.cap")));  // validated before creating
}

TEST(CaptureTest, AppendReportsErrorsWithoutThrowing) {
    CaptureWriter w;
    std::error_code ec;
    w.append(Direction::FromDevice, nanoseconds{0}, to_bytes("x"), ec);
    EXPECT_EQ(ec, std::errc::bad_file_descriptor);
    w.flush();  // harmless on a closed writer

    TempDir dir;
    w.open(dir.file("neg.cap"), {});
    w.append(Direction::FromDevice, nanoseconds{-1}, to_bytes("x"), ec);
    EXPECT_EQ(ec, std::errc::invalid_argument);
    w.append(static_cast<Direction>(7), nanoseconds{0}, to_bytes("x"), ec);
    EXPECT_EQ(ec, std::errc::invalid_argument);
}

TEST(CaptureTest, FileWithoutMagicIsRawReceiverOutput) {
    TempDir dir;
    const std::string path = dir.file("raw.bin");
    const auto data = to_bytes("[0102030405]garbage[0a0b]");
    write_file(path, data);
    const Capture c = Capture::load(path);
    EXPECT_TRUE(c.raw);
    EXPECT_EQ(c.version, 0);
    EXPECT_TRUE(c.metadata.empty());
    ASSERT_EQ(c.records.size(), 1U);
    EXPECT_EQ(c.records[0].direction, Direction::FromDevice);
    EXPECT_EQ(c.records[0].time, nanoseconds{0});
    EXPECT_EQ(c.records[0].bytes, data);
    EXPECT_EQ(c.device_bytes(), data);
}

TEST(CaptureTest, EmptyFileIsAnEmptyRawCapture) {
    const Capture c = Capture::parse({}, "empty.bin");
    EXPECT_TRUE(c.raw);
    EXPECT_TRUE(c.records.empty());
}

TEST(CaptureTest, RawFileMayStartWithSomeMagicLetters) {
    const auto data = to_bytes("ZSTARX...");  // diverges from the magic: raw
    const Capture c = Capture::parse(data, "raw.bin");
    EXPECT_TRUE(c.raw);
    ASSERT_EQ(c.records.size(), 1U);
    EXPECT_EQ(c.records[0].bytes, data);
}

TEST(CaptureTest, MissingFileThrowsOsErrorWithPath) {
    try {
        (void)Capture::load("/nonexistent-zstar.cap");
        FAIL();
    } catch (const std::system_error& e) {
        EXPECT_EQ(e.code(), std::errc::no_such_file_or_directory);
        EXPECT_NE(std::string(e.what()).find("/nonexistent-zstar.cap"), std::string::npos);
    }
}

TEST(CaptureTest, DirectoryIsAnOsErrorNotAnEmptyCapture) {
    TempDir dir;
    std::filesystem::create_directories(dir.file("sub"));
    try {
        (void)Capture::load(dir.file("sub"));
        FAIL();
    } catch (const std::system_error& e) {
        EXPECT_EQ(e.code(), std::errc::is_a_directory);
    }
}

TEST(CaptureTest, EveryTruncationPointGivesAPrefixATailReportOrACleanError) {
    CaptureBuilder b("device: /dev/ttyACM0\nrecorded: 2024-05-01T12:30:00Z\n");
    b.record(1, 0, "R").record(0, 1000, "N").record(0, 2000, "").record(0, 3000, "[0102]");
    const auto& full = b.bytes();
    const auto boundaries = b.boundaries();
    const std::size_t full_records = boundaries.size() - 1;
    for (std::size_t cut = 1; cut < full.size(); ++cut) {
        SCOPED_TRACE("cut at " + std::to_string(cut));
        const std::span<const std::byte> prefix(full.data(), cut);
        const auto at = std::find(boundaries.begin(), boundaries.end(), cut);
        if (at != boundaries.end()) {
            // No record count in the format: a cut between records is a shorter valid capture.
            for (const TailPolicy policy : {TailPolicy::Accept, TailPolicy::Strict}) {
                const Capture c = Capture::parse(prefix, "test.cap", policy);
                EXPECT_FALSE(c.raw);
                EXPECT_EQ(c.records.size(), static_cast<std::size_t>(at - boundaries.begin()));
                EXPECT_FALSE(c.truncated_tail);
            }
        } else if (cut < boundaries.front()) {
            // Inside the header or the metadata: there is no record to keep.
            expect_bad(prefix, "truncated");
        } else {
            // Inside a record: the complete ones before it, and a report of the rest.
            const auto next = std::upper_bound(boundaries.begin(), boundaries.end(), cut);
            const std::size_t start = *(next - 1);
            const Capture c = Capture::parse(prefix, "test.cap");
            EXPECT_EQ(c.records.size(), static_cast<std::size_t>(next - 1 - boundaries.begin()));
            ASSERT_TRUE(c.truncated_tail);
            EXPECT_EQ(c.truncated_tail->offset, start);
            EXPECT_EQ(c.truncated_tail->bytes, cut - start);
            EXPECT_NE(c.truncated_tail->reason.find("truncated"), std::string::npos);
            // Strict: the old behaviour, an error naming the offset.
            try {
                (void)Capture::parse(prefix, "test.cap", TailPolicy::Strict);
                ADD_FAILURE() << "strict parse accepted a truncated record";
            } catch (const std::system_error& e) {
                EXPECT_EQ(e.code(), make_error_code(Errc::BadCapture)) << e.what();
                EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
            }
        }
    }
    const Capture c = Capture::parse(full, "test.cap");
    EXPECT_EQ(c.records.size(), full_records);
    EXPECT_FALSE(c.truncated_tail);
    EXPECT_EQ(c.truncation_warning("test.cap"), "");
}

TEST(CaptureTest, UnknownVersionIsRejected) {
    expect_bad(CaptureBuilder("", 2).bytes(), "version 2");
    expect_bad(CaptureBuilder("", 0).bytes(), "version 0");
}

TEST(CaptureTest, NonZeroReservedFieldIsRejected) {
    expect_bad(CaptureBuilder("", 1, 1).bytes(), "reserved");
}

TEST(CaptureTest, AbsurdMetadataLengthIsRejectedBeforeReading) {
    auto bytes = CaptureBuilder("").bytes();
    bytes.resize(12);
    put_le(bytes, 0xFFFFFFFFU, 4);
    expect_bad(bytes, "exceeds the limit");
    bytes.resize(12);
    put_le(bytes, 64 * 1024 + 1, 4);
    bytes.resize(bytes.size() + 64 * 1024 + 1, std::byte{'a'});
    expect_bad(bytes, "exceeds the limit");
}

TEST(CaptureTest, MetadataLengthPastTheEndIsRejected) {
    auto bytes = CaptureBuilder("").bytes();
    bytes.resize(12);
    put_le(bytes, 100, 4);
    bytes.push_back(std::byte{'a'});
    expect_bad(bytes, "truncated metadata");
}

TEST(CaptureTest, RecordLengthNoCaptureCouldHoldIsDamageNotATruncatedTail) {
    CaptureBuilder b("");
    b.record(0, 0, "ok").record_with_length(0, 10, 0xFFFFFFFFU, "short");
    expect_bad(b.bytes(), "runs past the end");
    expect_bad(b.bytes(), "damaged record");
}

TEST(CaptureTest, RecordLengthJustPastTheEndIsATruncatedTail) {
    CaptureBuilder b2("");
    b2.record_with_length(0, 10, 6, "short");  // one byte missing: a cut, as far as anyone can tell
    const Capture c = Capture::parse(b2.bytes(), "test.cap");
    EXPECT_TRUE(c.records.empty());
    ASSERT_TRUE(c.truncated_tail);
    EXPECT_EQ(c.truncated_tail->offset, 16U);
    EXPECT_EQ(c.truncated_tail->bytes, 13U + 5U);
    EXPECT_NE(c.truncated_tail->reason.find("length 6 runs past the end"), std::string::npos);
    try {
        (void)Capture::parse(b2.bytes(), "test.cap", TailPolicy::Strict);
        ADD_FAILURE() << "strict parse accepted it";
    } catch (const std::system_error& e) {
        EXPECT_NE(std::string(e.what()).find("byte offset 25"), std::string::npos) << e.what();
    }
}

TEST(CaptureTest, DamageInAShortTailIsStillAnError) {
    // A cut last record is only forgiven if what there is of it is well formed.
    auto bytes = CaptureBuilder("").record(0, 0, "ok").bytes();
    bytes.push_back(std::byte{7});  // direction 7, then the file ends
    expect_bad(bytes, "direction 7");
    auto bytes2 = CaptureBuilder("").record(0, 0, "ok").bytes();
    bytes2.push_back(std::byte{0});
    put_le(bytes2, 0x8000000000000000ULL, 8);  // time out of range, length missing
    expect_bad(bytes2, "time out of range");
}

TEST(CaptureTest, InvalidDirectionIsRejectedWithItsOffset) {
    CaptureBuilder b("a: b\n");  // metadata 5 bytes, so the first record starts at 21
    b.record(0, 0, "x").record(2, 5, "y");
    expect_bad(b.bytes(), "byte offset 35");
    CaptureBuilder b2("");
    b2.record(0xFF, 0, "");
    expect_bad(b2.bytes(), "direction 255");
}

TEST(CaptureTest, TimeAboveInt64IsRejected) {
    CaptureBuilder b("");
    b.record(0, 0x8000000000000000ULL, "x");
    expect_bad(b.bytes(), "time out of range");
}

TEST(CaptureTest, MetadataValuesMayContainColonsAndWhitespaceIsTrimmed) {
    CaptureBuilder b(
        "recorded: 2024-05-01T12:30:00Z\n"
        "  device :\t/dev/serial/by-id/usb-Freescale_ZSTAR3-if00  \r\n"
        "\n"
        "# a comment: ignored\n"
        "url: http://example.com:8080/a\n"
        "empty:\n"
        "notes: a: b: c");  // no final newline
    const Capture c = Capture::parse(b.bytes(), "meta.cap");
    const CaptureMetadata expected{{"recorded", "2024-05-01T12:30:00Z"},
                                   {"device", "/dev/serial/by-id/usb-Freescale_ZSTAR3-if00"},
                                   {"url", "http://example.com:8080/a"},
                                   {"empty", ""},
                                   {"notes", "a: b: c"}};
    EXPECT_EQ(c.metadata, expected);
    EXPECT_TRUE(c.records.empty());
}

TEST(CaptureTest, MalformedMetadataIsRejectedWithTheLineOffset) {
    expect_bad(CaptureBuilder("device: x\nno colon here\n").bytes(), "byte offset 26");
    expect_bad(CaptureBuilder(": value\n").bytes(), "empty key");
    expect_bad(CaptureBuilder("a: 1\na: 2\n").bytes(), "duplicate");
    expect_bad(CaptureBuilder(std::string_view("a: x\0y\n", 7)).bytes(), "NUL");
    expect_bad(CaptureBuilder("notes: \xC3\x28\n").bytes(), "UTF-8");
    expect_bad(CaptureBuilder("notes: \xED\xA0\x80\n").bytes(), "UTF-8");  // surrogate
    expect_bad(CaptureBuilder("notes: \xC0\xAF\n").bytes(), "UTF-8");      // overlong
}

TEST(CaptureTest, ZeroLengthMetadataAndNoRecordsIsValid) {
    const Capture c = Capture::parse(CaptureBuilder("").bytes(), "min.cap");
    EXPECT_FALSE(c.raw);
    EXPECT_EQ(c.version, 1);
    EXPECT_TRUE(c.metadata.empty());
    EXPECT_TRUE(c.records.empty());
}

TEST(CaptureTest, SurvivesPseudoRandomCorruption) {
    CaptureBuilder b("device: x\n");
    b.record(0, 1, "[0102030405]").record(1, 2, "V").record(0, 3, "abcdefgh");
    const auto original = b.bytes();
    std::uint32_t state = 12345;
    auto next = [&state] {
        state = state * 1103515245U + 12345U;
        return state >> 8U;
    };
    for (int i = 0; i < 5000; ++i) {
        auto bytes = original;
        const std::uint32_t flips = 1 + next() % 4;
        for (std::uint32_t k = 0; k < flips; ++k) {
            bytes[next() % bytes.size()] = static_cast<std::byte>(next() & 0xFFU);
        }
        try {
            const Capture c = Capture::parse(bytes, "fuzz.cap");
            std::size_t total = 0;
            for (const auto& r : c.records) {
                total += r.bytes.size();
            }
            EXPECT_LE(total, bytes.size());
        } catch (const std::system_error& e) {
            EXPECT_EQ(e.code(), make_error_code(Errc::BadCapture)) << e.what();
        }
    }
}

}  // namespace
}  // namespace zstar::driver::capture_test
