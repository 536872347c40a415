// Command encoder: exact bytes and reply shapes; forbidden letters cannot be produced.
#include "zstar/driver/commands.hpp"

#include <gtest/gtest.h>

namespace zstar::driver {
namespace {

std::string wire(const Command& c) {
    return {reinterpret_cast<const char*>(c.wire().data()), c.wire().size()};
}

TEST(CommandsTest, EncodesTheStartUpCommands) {
    ReceiverConfig config;
    EXPECT_EQ(wire(command::stop_burst()), "x");
    EXPECT_EQ(wire(command::select_mode(config)), "R");
    EXPECT_TRUE(command::select_mode(config).reply.first_bytes.test('N'));
    config.mode16 = true;
    const Command r = command::select_mode(config);
    EXPECT_EQ(wire(r), "r");
    EXPECT_TRUE(r.reply.first_bytes.test('z'));
    EXPECT_TRUE(r.reply.first_bytes.test('Z'));
    EXPECT_FALSE(r.reply.first_bytes.test('N'));
    EXPECT_EQ(wire(command::hello()), "C");
    EXPECT_EQ(command::read_connected().reply.length, 3U);
    EXPECT_FALSE(command::read_connected().reply.first_bytes.test('['));
    EXPECT_EQ(command::identify().reply.length, 5U);
    EXPECT_EQ(command::calibration(false).reply.length, 9U);
    EXPECT_EQ(command::calibration(true).reply.length, 15U);
    EXPECT_EQ(command::poll_extended().reply.length, 17U);
}

TEST(CommandsTest, FocusEncodesTheIndexRawOrAscii) {
    EXPECT_EQ(wire(command::focus(0, IndexEncoding::Raw)), std::string("N\x00", 2));
    EXPECT_EQ(wire(command::focus(15, IndexEncoding::Raw)), "N\x0F");
    EXPECT_EQ(wire(command::focus(9, IndexEncoding::Ascii)), "N9");
    EXPECT_EQ(wire(command::focus(10, IndexEncoding::Ascii)), "NA");
    EXPECT_EQ(wire(command::focus(15, IndexEncoding::Ascii)), "NF");
}

TEST(CommandsTest, BurstMaskByteOrderIsConfigurable) {
    EXPECT_EQ(wire(command::start_burst(0x0102, true)), "X\x01\x02");
    EXPECT_EQ(wire(command::start_burst(0x0102, false)), "X\x02\x01");
    EXPECT_EQ(decode_mask(0x01, 0x02, true), 0x0102);
    EXPECT_EQ(decode_mask(0x01, 0x02, false), 0x0201);
}

TEST(CommandsTest, ForbiddenLettersAreRecognised) {
    for (char c : std::string("ZhQka0123456789")) {
        EXPECT_TRUE(is_forbidden_command(static_cast<std::uint8_t>(c))) << c;
    }
    for (char c : std::string("xRrCnNWKXvI")) {
        EXPECT_FALSE(is_forbidden_command(static_cast<std::uint8_t>(c))) << c;
    }
}

}  // namespace
}  // namespace zstar::driver
