// zstar-fake --replay reads captures the way the other readers do: a last record cut short (a
// crash or a full disk while recording) is left out with a warning, the complete ones replayed.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/driver/capture.hpp"
#include "zstar/fake/sources.hpp"

#include "test_util.hpp"

namespace zstar::fake {
namespace {

using std::chrono::nanoseconds;

std::vector<std::byte> to_bytes(std::string_view s) {
    std::vector<std::byte> out;
    for (const char c : s) {
        out.push_back(static_cast<std::byte>(c));
    }
    return out;
}

std::vector<std::uint8_t> u8(std::string_view s) {
    return {s.begin(), s.end()};
}

TEST(ReplayBytesTest, ACutLastRecordIsLeftOutWithAWarning) {
    test::TempDir dir;
    const std::string path = dir.file("session.cap");
    driver::CaptureWriter w;
    w.open(path, {});
    std::error_code ec;
    w.append(driver::Direction::ToDevice, nanoseconds{0}, to_bytes("R"), ec);
    w.append(driver::Direction::FromDevice, nanoseconds{10}, to_bytes("N"), ec);
    w.append(driver::Direction::FromDevice, nanoseconds{20}, to_bytes("[0102"), ec);
    w.append(driver::Direction::FromDevice, nanoseconds{30}, to_bytes("030405]"), ec);
    w.close();
    ASSERT_FALSE(ec) << ec.message();

    const ReplayBytes whole = load_replay_bytes(path);
    EXPECT_EQ(whole.bytes, u8("N[0102030405]"));
    EXPECT_EQ(whole.warning, "");

    // Cut 3 bytes off the end: the last record's payload is incomplete.
    const auto size = std::filesystem::file_size(path);
    std::filesystem::resize_file(path, size - 3);
    const ReplayBytes cut = load_replay_bytes(path);
    EXPECT_EQ(cut.bytes, u8("N[0102"));
    EXPECT_NE(cut.warning.find(path + ": last record truncated"), std::string::npos) << cut.warning;
}

TEST(ReplayBytesTest, DamageBeforeTheLastRecordIsStillAnError) {
    test::TempDir dir;
    const std::string path = dir.file("junk.cap");
    std::ofstream(path) << "ZSTARCAP but not really a capture";
    const std::string raw = dir.file("raw.bin");
    std::ofstream(raw) << "[0102030405]";
    // A raw byte dump is replayed whole (it has no records to cut).
    EXPECT_EQ(load_replay_bytes(raw).bytes, u8("[0102030405]"));
    EXPECT_EQ(load_replay_bytes(raw).warning, "");
    EXPECT_THROW(static_cast<void>(load_replay_bytes(path)), std::system_error);
    EXPECT_THROW(static_cast<void>(load_replay_bytes(dir.file("missing.cap"))), std::system_error);
}

}  // namespace
}  // namespace zstar::fake
