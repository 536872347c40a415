// Command encoder: exact bytes and reply shapes; forbidden letters cannot be produced; the
// recogniser gives every encoder's command back and stays inside the bytes it is given.
#include "zstar/driver/commands.hpp"

#include <cstdint>
#include <string>
#include <vector>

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

/// Every command the encoders can produce under `config`.
std::vector<Command> every_command(const ReceiverConfig& config) {
    std::vector<Command> all{command::stop_burst(),
                             command::select_mode(config),
                             command::hello(),
                             command::read_connected(),
                             command::identify(),
                             command::calibration(config.mode16),
                             command::poll_extended(),
                             command::read_info()};
    for (unsigned i = 0; i < 16; ++i) {
        all.push_back(command::focus(static_cast<std::uint8_t>(i), config.index_encoding));
    }
    for (const unsigned mask : {0x0000U, 0x0001U, 0x0102U, 0x00FFU, 0x8000U, 0x5A7BU, 0xFFFFU}) {
        all.push_back(
            command::start_burst(static_cast<std::uint16_t>(mask), config.mask_msb_first));
    }
    return all;
}

std::vector<ReceiverConfig> every_config() {
    std::vector<ReceiverConfig> configs;
    for (const bool mode16 : {false, true}) {
        for (const IndexEncoding encoding : {IndexEncoding::Raw, IndexEncoding::Ascii}) {
            for (const bool msb_first : {true, false}) {
                for (const char* r_replies : {"zZ", "z", "Z"}) {
                    ReceiverConfig config;
                    config.mode16 = mode16;
                    config.index_encoding = encoding;
                    config.mask_msb_first = msb_first;
                    config.r_replies = r_replies;
                    configs.push_back(config);
                }
            }
        }
    }
    return configs;
}

void expect_same(const Command& got, const Command& want) {
    EXPECT_EQ(wire(got), wire(want));
    EXPECT_EQ(got.size, want.size);
    EXPECT_EQ(got.name, want.name);
    EXPECT_EQ(got.reply.length, want.reply.length);
    EXPECT_EQ(got.reply.first_bytes, want.reply.first_bytes);
    EXPECT_EQ(got.reply.text, want.reply.text);
}

TEST(CommandsTest, RecogniseGivesBackWhatEveryEncoderProduced) {
    for (const ReceiverConfig& config : every_config()) {
        for (const Command& cmd : every_command(config)) {
            SCOPED_TRACE(std::string(cmd.name) + " " + wire(cmd) + (config.mode16 ? " 16" : " 8") +
                         (config.mask_msb_first ? " msb" : " lsb") + " r=" + config.r_replies);
            // Alone, and followed by more bytes (which it must leave alone).
            std::vector<std::uint8_t> bytes(cmd.wire().begin(), cmd.wire().end());
            for (int pass = 0; pass < 2; ++pass) {
                const command::Recognised r = command::recognise(bytes, config);
                ASSERT_TRUE(r.command.has_value());
                EXPECT_FALSE(r.truncated);
                EXPECT_EQ(r.consumed, cmd.size);
                expect_same(*r.command, cmd);
                if (cmd.bytes[0] == 'N') {
                    EXPECT_EQ(r.sensor,
                              cmd.bytes[1] <= 0x0F  ? cmd.bytes[1]
                              : cmd.bytes[1] <= '9' ? cmd.bytes[1] - '0'
                                                    : cmd.bytes[1] - 'A' + 10);
                }
                if (cmd.bytes[0] == 'X') {
                    EXPECT_EQ(r.mask,
                              decode_mask(cmd.bytes[1], cmd.bytes[2], config.mask_msb_first));
                }
                bytes.insert(bytes.end(), {'X', 0x00, 0x01, 'K'});
            }
        }
    }
}

TEST(CommandsTest, RecogniseDecodesTheFocusIndexInEitherEncoding) {
    for (const IndexEncoding configured : {IndexEncoding::Raw, IndexEncoding::Ascii}) {
        ReceiverConfig config;
        config.index_encoding = configured;
        for (const IndexEncoding sent : {IndexEncoding::Raw, IndexEncoding::Ascii}) {
            for (unsigned i = 0; i < 16; ++i) {
                const Command cmd = command::focus(static_cast<std::uint8_t>(i), sent);
                const command::Recognised r = command::recognise(cmd.wire(), config);
                ASSERT_TRUE(r.command.has_value()) << wire(cmd);
                EXPECT_EQ(r.sensor, i);
                EXPECT_EQ(wire(*r.command), wire(cmd));
            }
        }
    }
    // A parameter that neither encoding produces takes its byte but is no encoder's command.
    for (const std::uint8_t param :
         std::vector<std::uint8_t>{0x10, 0x2F, 0x3A, 0x40, 'G', 'a', 0xFF}) {
        const std::vector<std::uint8_t> bytes{'N', param};
        const command::Recognised r = command::recognise(bytes, ReceiverConfig{});
        EXPECT_FALSE(r.command.has_value()) << int{param};
        EXPECT_FALSE(r.truncated);
        EXPECT_EQ(r.consumed, 2U);
    }
}

TEST(CommandsTest, RecogniseTakesEveryLeadingByteAndStaysInsideTheSpan) {
    for (const bool mode16 : {false, true}) {
        ReceiverConfig config;
        config.mode16 = mode16;
        for (unsigned lead = 0; lead < 256; ++lead) {
            // The same prefix in front of two different tails: nothing past the span may count.
            for (std::size_t length = 1; length <= 16; ++length) {
                std::vector<std::uint8_t> a(length + 16, 0x00);
                std::vector<std::uint8_t> b(length + 16, 0xFF);
                for (std::size_t i = 0; i < length; ++i) {
                    a[i] = b[i] = static_cast<std::uint8_t>(i == 0 ? lead : 0x01 + i);
                }
                const command::Recognised ra =
                    command::recognise(std::span(a).first(length), config);
                const command::Recognised rb =
                    command::recognise(std::span(b).first(length), config);
                ASSERT_GE(ra.consumed, 1U) << lead;
                ASSERT_LE(ra.consumed, length) << lead;
                EXPECT_EQ(ra.consumed, rb.consumed) << lead;
                EXPECT_EQ(ra.truncated, rb.truncated) << lead;
                ASSERT_EQ(ra.command.has_value(), rb.command.has_value()) << lead;
                if (ra.command) {
                    EXPECT_EQ(wire(*ra.command), wire(*rb.command));
                    EXPECT_EQ(ra.command->size, ra.consumed);
                    EXPECT_FALSE(is_forbidden_command(static_cast<std::uint8_t>(lead)));
                }
                if (ra.truncated) {
                    EXPECT_EQ(ra.consumed, length);
                    EXPECT_FALSE(ra.command.has_value());
                }
            }
        }
    }
    EXPECT_EQ(command::recognise({}, ReceiverConfig{}).consumed, 0U);
    EXPECT_FALSE(command::recognise({}, ReceiverConfig{}).command.has_value());
}

TEST(CommandsTest, ForbiddenAndUnknownLettersTakeTheirDocumentedLength) {
    const auto consumed = [](char letter, bool mode16) {
        ReceiverConfig config;
        config.mode16 = mode16;
        const std::vector<std::uint8_t> bytes(16, static_cast<std::uint8_t>(letter));
        const command::Recognised r = command::recognise(bytes, config);
        EXPECT_FALSE(r.command.has_value()) << letter;
        EXPECT_FALSE(r.truncated) << letter;
        return r.consumed;
    };
    for (const bool mode16 : {false, true}) {
        EXPECT_EQ(consumed('Z', mode16), 1U);
        EXPECT_EQ(consumed('h', mode16), 3U);
        EXPECT_EQ(consumed('a', mode16), 2U);
        EXPECT_EQ(consumed('Q', mode16), 2U);
        EXPECT_EQ(consumed('k', mode16), mode16 ? 13U : 7U);
        for (char digit = '0'; digit <= '9'; ++digit) {
            EXPECT_EQ(consumed(digit, mode16), 1U);
        }
        // Letters the driver never sends, with or without parameters on the stick.
        for (const char letter : std::string("VGgUuSABHMmOJjLlPp>")) {
            EXPECT_EQ(consumed(letter, mode16), 1U) << letter;
        }
    }
}

TEST(CommandsTest, RecogniseReportsATruncatedParameter) {
    ReceiverConfig config;
    config.mode16 = true;
    const std::vector<std::vector<std::uint8_t>> whole{
        {'N', 0x03},
        {'X', 0x00, 0x01},
        {'h', 0x12, 0x34},
        {'a', 0x05},
        {'Q', 'Q'},
        std::vector<std::uint8_t>(13, 'k'),
    };
    for (const auto& bytes : whole) {
        for (std::size_t length = 1; length < bytes.size(); ++length) {
            // Exactly `length` bytes on the heap: reading one more would be out of bounds.
            const std::vector<std::uint8_t> cut(
                bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(length));
            const command::Recognised r = command::recognise(cut, config);
            EXPECT_TRUE(r.truncated) << bytes[0] << " " << length;
            EXPECT_EQ(r.consumed, length);
            EXPECT_FALSE(r.command.has_value());
        }
        const command::Recognised r = command::recognise(bytes, config);
        EXPECT_FALSE(r.truncated) << bytes[0];
        EXPECT_EQ(r.consumed, bytes.size());
    }
}

}  // namespace
}  // namespace zstar::driver
