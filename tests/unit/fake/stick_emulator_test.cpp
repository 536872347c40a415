// StickEmulator: every reply byte for byte, split commands, burst frames, timestamps, async
// answers.
#include "zstar/fake/stick_emulator.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/fake/sources.hpp"

namespace zstar::fake::stick_emulator_test {
namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes bytes(std::string_view s) {
    return Bytes(s.begin(), s.end());
}

std::string text(const Bytes& b) {
    return std::string(b.begin(), b.end());
}

/// A level board with a distinctive reading (+1, -2, +63) and button 1 held.
constexpr SensorSample kPose{{1, -2, 63}, 0b001};

StickEmulator make(StickConfig config = {}, SampleSource source = constant_source(kPose)) {
    return StickEmulator(std::move(config), std::move(source));
}

std::string send(StickEmulator& stick, std::string_view command) {
    return text(stick.on_host_bytes(bytes(command)));
}

std::string period(StickEmulator& stick) {
    std::optional<Bytes> out = stick.next_period();
    EXPECT_TRUE(out.has_value());
    return out ? text(*out) : std::string();
}

/// The frames of one period's output (split before each '[').
std::vector<std::string> frames_of(const std::string& s) {
    std::vector<std::string> out;
    for (const Bytes& chunk : split_before_frames(bytes(s))) {
        out.push_back(text(chunk));
    }
    return out;
}

std::uint32_t frame_ticks(const std::string& frame) {
    return static_cast<std::uint32_t>(std::stoul(frame.substr(1, 6), nullptr, 16));
}

unsigned frame_mm(const std::string& frame) {
    return static_cast<unsigned>(std::stoul(frame.substr(7, 2), nullptr, 16));
}

unsigned frame_ss(const std::string& frame) {
    return static_cast<unsigned>(std::stoul(frame.substr(frame.size() - 3, 2), nullptr, 16));
}

using namespace std::string_literals;

struct ReplyCase {
    std::string command;
    std::string reply;
};

TEST(StickEmulatorTest, Answers8BitCommandsByteForByte) {
    const std::vector<ReplyCase> cases = {
        {"R", "N"},
        {"C", "c"},
        {"I", "ZSTAR3 fake receiver (zstar-fake)\r\n"},
        {"n", "\x00\x00\x01"s},
        {"W", "\x02\x01\x00\x03\x00"s},
        {"K", "X\x00\x3FY\x00\x3FZ\x00\x3F"s},
        {"G", "\x00"s},
        {"m", "\x02"s},
        {"S", "\xB4\xB0"},
        {"A", "a\x05"},
        {"B", "b\x01"},
        {"H", "h\x12\x34"},
        {"O", "X\x00Y\x00Z\x00"s},
        {"V", "x\x01y\xFEz\x3F"},
        {"v",
         "x\x01\x00y\xFE\x00z\x3F\x00s\x01t\x00\x00"
         "b\x00\x00"s},
        {"X\xFF\xFF", "x\x00\x01"s},
        {"x", "X"},
        {"u", ""},
        {"U", ""},
    };
    for (const ReplyCase& c : cases) {
        StickEmulator stick = make();
        EXPECT_EQ(send(stick, c.command), c.reply) << "command " << c.command;
        EXPECT_EQ(stick.forbidden_commands(), 0U) << "command " << c.command;
    }
}

TEST(StickEmulatorTest, ReplyLengthsDependOnTheWorkMode) {
    StickEmulator stick = make();
    EXPECT_EQ(send(stick, "r"), "z");
    EXPECT_TRUE(stick.mode16());
    EXPECT_EQ(send(stick, "K"), "X\x00\x00\x3F\x00Y\x00\x00\x3F\x00Z\x00\x00\x3F\x00"s);
    EXPECT_EQ(send(stick, "V"), "x\x01\x00y\xFE\x00z\x3F\x00"s);
    EXPECT_EQ(send(stick, "v").size(), 17U);
    EXPECT_EQ(send(stick, "R"), "N");
    EXPECT_FALSE(stick.mode16());
    EXPECT_EQ(send(stick, "K").size(), 9U);
    EXPECT_EQ(send(stick, "V").size(), 6U);
    EXPECT_EQ(send(stick, "v").size(), 17U);
}

TEST(StickEmulatorTest, RReplyIsConfigurable) {
    StickConfig config;
    config.dialect.r_reply = 'Z';
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "r"), "Z");
}

TEST(StickEmulatorTest, FocusUsesTheLowNibbleAndEchoesTheByte) {
    StickConfig config;
    config.sensors = 16;
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "n"), "\x00\xFF\xFF"s);
    EXPECT_EQ(send(stick, "N\x03"), "n\x03");
    EXPECT_EQ(stick.focus(), 3U);
    EXPECT_EQ(send(stick, "n"), "\x03\xFF\xFF"s);
    EXPECT_EQ(send(stick, "NB"), "nB");  // ASCII 'B' = 0x42 -> sensor 2
    EXPECT_EQ(stick.focus(), 2U);
    EXPECT_EQ(send(stick, "N5"), "n5");
    EXPECT_EQ(stick.focus(), 5U);
}

TEST(StickEmulatorTest, ConnectedMaskIsMostSignificantByteFirst) {
    StickConfig config;
    config.sensors = 10;
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "n"), "\x00\x03\xFF"s);
    EXPECT_EQ(send(stick, "X\xFF\xFF"), "x\x03\xFF");
}

TEST(StickEmulatorTest, SetCommandsAnswerSynchronouslyThenAsynchronously) {
    StickEmulator stick = make();
    EXPECT_EQ(send(stick, "g\x02"), "G\x00"s);
    EXPECT_EQ(send(stick, "G"), "\x02");
    EXPECT_TRUE(stick.has_pending_async());
    EXPECT_EQ(period(stick), "{g0000}");
    EXPECT_EQ(period(stick), "");  // once only
    EXPECT_EQ(send(stick, "M\x01"), "m\x00"s);
    EXPECT_EQ(send(stick, "m"), "\x01");
    EXPECT_EQ(period(stick), "{M0000}");
}

TEST(StickEmulatorTest, AsyncAnswersCarryTheFocusedSensor) {
    StickConfig config;
    config.sensors = 16;
    StickEmulator stick = make(config);
    send(stick, "N\x0C");
    send(stick, "L\x10\x01");
    send(stick, "l");
    send(stick, "P\x01\x02\x03\x04\x05");
    send(stick, "p");
    send(stick, ">\x01");
    EXPECT_EQ(period(stick), "{L000C}{l000C}{P000C}{p000C}{>000C}");
}

TEST(StickEmulatorTest, DigitalSensorCommandsReplyAndRelay) {
    StickEmulator stick = make();
    EXPECT_EQ(send(stick, "L\x10\x01"), "l\x00"s);
    EXPECT_EQ(send(stick, "l"), "L\x00"s);
    EXPECT_EQ(send(stick, "P\x01\x02\x03\x04\x05"), "p\x00"s);
    EXPECT_EQ(send(stick, "p"), "P\x00"s);
    EXPECT_EQ(send(stick, ">\x01"), "<\x00"s);
    EXPECT_EQ(send(stick, "J\x10\x02\xAB\xCD"), "j\x00"s);
    EXPECT_EQ(send(stick, "j\x0F\x03"), "J\x00"s);
    EXPECT_EQ(period(stick), "{L0000}{l0000}{P0000}{p0000}{>0000}{J0000}{j000000ABCD}");
    EXPECT_EQ(send(stick,
                   "j\x10"
                   "1"),
              "J\x00"s);  // ASCII length '1'
    EXPECT_EQ(period(stick), "{j0000AB}");
    EXPECT_EQ(send(stick, "J\x10\x09"), "j\x01"s);  // impossible length: refused, no data read
    EXPECT_EQ(send(stick, "C"), "c");
    EXPECT_EQ(period(stick), "");
}

TEST(StickEmulatorTest, CommandsSplitAcrossCallsGiveTheSameBytes) {
    const std::string script =
        "RCInWKGmSABHOVvN\x01g\x02M\x01J\x20\x01\x55j\x20\x01L\x01\x02P\x01\x02\x03\x04\x05>\x01"
        "X\x00\x01xrKVvR"s;
    StickEmulator whole = make();
    const std::string expected = send(whole, script);
    EXPECT_FALSE(expected.empty());
    StickEmulator split = make();
    std::string got;
    for (const char c : script) {
        got += send(split, std::string(1, c));
    }
    EXPECT_EQ(got, expected);
    EXPECT_EQ(split.host_bytes(), bytes(script));
    // Every split point of a two-chunk delivery too.
    for (std::size_t cut = 1; cut < script.size(); ++cut) {
        StickEmulator two = make();
        std::string reply = send(two, script.substr(0, cut));
        reply += send(two, script.substr(cut));
        EXPECT_EQ(reply, expected) << "cut at " << cut;
    }
}

TEST(StickEmulatorTest, ForbiddenCommandsAreCountedAndIgnored) {
    StickEmulator stick = make();
    // h/a/Q/k parameters are consumed: the 'X' bytes inside them must not start a burst.
    const std::string forbidden =
        "Zh\x58\x58"
        "aXQXkXXXXXX0123456789"s;
    EXPECT_EQ(send(stick, forbidden), "");
    EXPECT_EQ(stick.forbidden_commands(), 15U);
    EXPECT_FALSE(stick.bursting());
    EXPECT_EQ(send(stick, "C"), "c");  // still in step
    EXPECT_EQ(period(stick), "");
}

TEST(StickEmulatorTest, CalibrationWriteTakesTwelveBytesIn16BitMode) {
    StickEmulator stick = make();
    send(stick, "r");
    EXPECT_EQ(send(stick, "kXXXXXXXXXXXXC"), "c");
    EXPECT_EQ(stick.forbidden_commands(), 1U);
    EXPECT_FALSE(stick.bursting());
}

TEST(StickEmulatorTest, UnknownBytesAreIgnored) {
    StickEmulator stick = make();
    EXPECT_EQ(send(stick,
                   "\xFF\x00"
                   "DEFTYz\r\n"s),
              "");
    EXPECT_EQ(stick.forbidden_commands(), 0U);
    EXPECT_EQ(send(stick, "C"), "c");
}

TEST(StickEmulatorTest, NoFramesUntilBurstMode) {
    StickEmulator stick = make();
    EXPECT_EQ(period(stick), "");
    EXPECT_EQ(stick.ticks(), 0x100000U);
    EXPECT_EQ(stick.frames_generated(), 0U);
}

TEST(StickEmulatorTest, BurstFrame8BitIsExact) {
    StickEmulator stick = make();
    send(stick, "X\x00\x01"s);
    EXPECT_TRUE(stick.bursting());
    // t=100000, mm=0x80 (120 Hz, 8-bit, sensor 0), 4 x (01 FE 3F dd=01), ss=01 (button 1).
    EXPECT_EQ(period(stick), "[1000008001FE3F0101FE3F0101FE3F0101FE3F0101]");
    EXPECT_EQ(stick.frames_generated(), 1U);
}

TEST(StickEmulatorTest, BurstFrame16BitIsExact) {
    StickEmulator stick = make();
    send(stick, "rX\x00\x01"s);
    const std::string sample = "0100FE003F0001";
    EXPECT_EQ(period(stick), "[100000A0" + sample + sample + sample + sample + "01]");
}

TEST(StickEmulatorTest, ReproducesTheCapturedThirdPartyFrames) {
    // docs/receiver-protocol.md section 5, worked examples (8-bit captures).
    StickConfig config;
    config.first_ticks = 0x414AA0;
    StickEmulator fast = make(
        config,
        sequence_source({{{1, -1, 21}, 0}, {{1, -1, 21}, 0}, {{1, -1, 21}, 0}, {{2, -1, 19}, 0}}));
    send(fast, "X\xFF\xFF");
    EXPECT_EQ(period(fast), "[414AA08001FF150101FF150101FF150102FF130100]");

    config.first_ticks = 0x7427C9;
    config.samples_per_frame = 1;
    StickEmulator slow = make(config, sequence_source({{{0, 0, 21}, 0}}));
    send(slow, "X\xFF\xFF");
    EXPECT_EQ(period(slow), "[7427C9000000150100]");
}

TEST(StickEmulatorTest, FrameLengthsAndManageByteForEveryRateAndMode) {
    struct Case {
        unsigned samples;
        bool mode16;
        std::size_t length;
        unsigned rate;
    };
    const Case cases[] = {{1, false, 20, 0b00},
                          {2, false, 28, 0b01},
                          {4, false, 44, 0b10},
                          {1, true, 26, 0b00},
                          {2, true, 40, 0b01},
                          {4, true, 68, 0b10}};
    for (const Case& c : cases) {
        StickConfig config;
        config.sensors = 16;
        config.samples_per_frame = c.samples;
        StickEmulator stick = make(config);
        send(stick, c.mode16 ? "r" : "R");
        send(stick, "X\x80\x00"s);  // sensor 15 only
        const std::string frame = period(stick);
        EXPECT_EQ(frame.size(), c.length);
        EXPECT_EQ(frame_mm(frame), (c.rate << 6) | ((c.mode16 ? 1U : 0U) << 5) | 15U);
        EXPECT_EQ(send(stick, "m"), std::string(1, static_cast<char>(c.rate)));
    }
}

TEST(StickEmulatorTest, RateCommandChangesSamplesPerFrame) {
    StickEmulator stick = make();
    send(stick, "M\x00"s);
    EXPECT_EQ(stick.samples_per_frame(), 1U);
    send(stick, "X\x00\x01"s);
    EXPECT_EQ(period(stick), "{M0000}[1000000001FE3F0101]");
    send(stick, "M\x01");
    EXPECT_EQ(send(stick, "m"), "\x01");
    EXPECT_EQ(period(stick), "{M0000}[10208D4001FE3F0101FE3F0101]");
    send(stick, "M1");  // not a rate code: answered, ignored
    EXPECT_EQ(stick.samples_per_frame(), 2U);
}

TEST(StickEmulatorTest, TimestampsStep8333On333Average) {
    StickEmulator stick = make();
    send(stick, "X\x00\x01"s);
    std::vector<std::uint32_t> ticks;
    for (int i = 0; i < 7; ++i) {
        ticks.push_back(frame_ticks(period(stick)));
    }
    const std::vector<std::uint32_t> expected = {0x100000,
                                                 0x100000 + 8333,
                                                 0x100000 + 16666,
                                                 0x100000 + 25000,
                                                 0x100000 + 33333,
                                                 0x100000 + 41666,
                                                 0x100000 + 50000};
    EXPECT_EQ(ticks, expected);
}

TEST(StickEmulatorTest, TimestampsWrapAt24Bits) {
    StickConfig config;
    config.first_ticks = 0xFFFFFF - 100;
    StickEmulator stick = make(config);
    send(stick, "X\x00\x01"s);
    EXPECT_EQ(frame_ticks(period(stick)), 0xFFFFFFU - 100);
    EXPECT_EQ(frame_ticks(period(stick)), 8333U - 101);
    EXPECT_EQ(period(stick).substr(0, 7), "[0040B5");  // 8232 + 8333 = 16565
}

TEST(StickEmulatorTest, SkippedPeriodsAdvanceTheClock) {
    StickEmulator stick = make();
    stick.skip_periods(3 * 1000 + 1);
    EXPECT_EQ(stick.ticks(), (0x100000U + 25'000'000U + 8333U) & kTicksMask);
    send(stick, "X\x00\x01"s);
    const std::uint32_t before = stick.ticks();
    EXPECT_EQ(frame_ticks(period(stick)), before);
    EXPECT_EQ(stick.ticks(), before + 8333U);
}

TEST(StickEmulatorTest, StatusByteMapsButtonsThroughTheConfiguredBits) {
    StickConfig config;
    config.dialect.button_bits = {3, 4, 5};
    config.samples_per_frame = 2;
    StickEmulator stick = make(config, sequence_source({{{0, 0, 0}, 0b010}, {{0, 0, 0}, 0b101}}));
    send(stick, "X\x00\x01"s);
    const std::string frame = period(stick);
    EXPECT_EQ(frame_ss(frame), 0x28U);  // last sample: buttons 1 and 3 -> bits 3 and 5
    EXPECT_EQ(send(stick, "v").substr(10, 1), "\x28");
}

TEST(StickEmulatorTest, SixteenSensorsGiveSixteenFramesInIndexOrder) {
    StickConfig config;
    config.sensors = 16;
    StickEmulator stick = make(config);
    send(stick, "X\xFF\xFF");
    for (int p = 0; p < 3; ++p) {
        const std::vector<std::string> frames = frames_of(period(stick));
        ASSERT_EQ(frames.size(), 16U);
        for (unsigned i = 0; i < 16; ++i) {
            EXPECT_EQ(frame_mm(frames[i]) & 0x0FU, i);
            EXPECT_EQ(frames[i].size(), 44U);
            EXPECT_EQ(frame_ticks(frames[i]), frame_ticks(frames[0]));
        }
    }
    EXPECT_EQ(stick.frames_generated(), 48U);
}

TEST(StickEmulatorTest, BurstMaskSelectsSensorsMostSignificantByteFirst) {
    StickConfig config;
    config.sensors = 16;
    StickEmulator stick = make(config);
    send(stick, "X\x01\x05"s);  // sensors 0, 2 and 8
    std::vector<unsigned> indexes;
    for (const std::string& f : frames_of(period(stick))) {
        indexes.push_back(frame_mm(f) & 0x0FU);
    }
    EXPECT_EQ(indexes, (std::vector<unsigned>{0, 2, 8}));
}

TEST(StickEmulatorTest, BurstMaskIgnoresSensorsThatAreNotConnected) {
    StickConfig config;
    config.sensors = 2;
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "X\xFF\xFF"), "x\x00\x03"s);
    EXPECT_EQ(frames_of(period(stick)).size(), 2U);
    send(stick, "X\x00\x04"s);  // sensor 2 only: not connected
    EXPECT_EQ(period(stick), "");
}

TEST(StickEmulatorTest, StopBurstEndsFrames) {
    StickEmulator stick = make();
    send(stick, "X\x00\x01"s);
    EXPECT_FALSE(period(stick).empty());
    EXPECT_EQ(send(stick, "x"), "X");
    EXPECT_FALSE(stick.bursting());
    EXPECT_EQ(period(stick), "");
}

TEST(StickEmulatorTest, AsyncAnswerComesBeforeTheFramesOfThePeriod) {
    StickEmulator stick = make();
    send(stick, "X\x00\x01"s);
    period(stick);
    send(stick, "g\x01");
    const std::string out = period(stick);
    EXPECT_EQ(out.substr(0, 8), "{g0000}[");
    EXPECT_EQ(out.size(), 7U + 44U);
}

TEST(StickEmulatorTest, ExhaustedSourceEndsTheStream) {
    StickEmulator stick = make({}, constant_source(kPose, 6));
    send(stick, "X\x00\x01"s);
    EXPECT_EQ(period(stick).size(), 44U);
    EXPECT_FALSE(stick.next_period().has_value());  // only 2 of 4 samples left: not sent
    EXPECT_TRUE(stick.exhausted());
    EXPECT_FALSE(stick.next_period().has_value());
    EXPECT_EQ(stick.frames_generated(), 1U);
}

TEST(StickEmulatorTest, NoBurstStickAnswersXButSendsNothing) {
    StickConfig config;
    config.bursts = false;
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "X\xFF\xFF"), "x\x00\x01"s);
    EXPECT_FALSE(stick.bursting());
    EXPECT_EQ(period(stick), "");
}

TEST(StickEmulatorTest, PollingPullsFreshSamplesWhileNotBursting) {
    StickEmulator stick = make({}, sequence_source({{{1, 0, 0}, 0}, {{2, 0, 0}, 0}}));
    EXPECT_EQ(send(stick, "V"), "x\x01y\x00z\x00"s);
    EXPECT_EQ(send(stick, "V"), "x\x02y\x00z\x00"s);
    EXPECT_EQ(send(stick, "V"), "x\x02y\x00z\x00"s);  // exhausted: the last value stays
    EXPECT_TRUE(stick.exhausted());
}

TEST(StickEmulatorTest, PollingReportsTheLastBurstSample) {
    StickConfig config;
    config.samples_per_frame = 2;
    StickEmulator stick = make(config, sequence_source({{{5, 0, 0}, 0}, {{6, 0, 0}, 0}}));
    send(stick, "X\x00\x01"s);
    period(stick);
    EXPECT_EQ(send(stick, "V"), "x\x06y\x00z\x00"s);
    EXPECT_EQ(send(stick, "N\x01V"), "n\x01x\x00y\x00z\x00"s);  // sensor 1 is not connected
}

TEST(StickEmulatorTest, CountsAreClippedToASignedByte) {
    StickConfig config;
    config.samples_per_frame = 1;
    StickEmulator stick = make(config, constant_source({{300, -300, 127}, 0}));
    send(stick, "X\x00\x01"s);
    EXPECT_EQ(period(stick), "[100000007F807F0100]");
    send(stick, "rX\x00\x01"s);
    EXPECT_EQ(period(stick), "[10208D207F0080007F000100]");
}

TEST(StickEmulatorTest, ResetRestoresPowerOnState) {
    StickConfig config;
    config.sensors = 4;
    StickEmulator stick = make(config);
    send(stick, "rN\x03M\x00X\xFF\xFFZ"s);
    period(stick);
    send(stick, "g\x01");
    send(stick, "N");  // incomplete command
    stick.reset();
    EXPECT_FALSE(stick.bursting());
    EXPECT_FALSE(stick.mode16());
    EXPECT_EQ(stick.focus(), 0U);
    EXPECT_EQ(stick.ticks(), 0x100000U);
    EXPECT_EQ(stick.samples_per_frame(), 4U);
    EXPECT_FALSE(stick.has_pending_async());
    EXPECT_EQ(send(stick, "C"), "c");           // the half-received N was dropped
    EXPECT_EQ(stick.forbidden_commands(), 1U);  // counters carry on
    EXPECT_EQ(stick.frames_generated(), 4U);
}

TEST(StickEmulatorTest, ReplayStreamsBytesVerbatimOneChunkPerPeriod) {
    StickEmulator stick = make({}, {});
    stick.set_burst_bytes(bytes("Nc[AAAA]{g0000}[BB\x01]junk[CC"));
    EXPECT_EQ(period(stick), "");  // not bursting yet
    EXPECT_EQ(send(stick, "X\xFF\xFF"), "x\x00\x01"s);
    EXPECT_EQ(period(stick), "Nc");
    EXPECT_EQ(period(stick), "[AAAA]{g0000}");
    EXPECT_EQ(period(stick), "[BB\x01]junk");
    EXPECT_EQ(period(stick), "[CC");
    EXPECT_FALSE(stick.next_period().has_value());
    EXPECT_TRUE(stick.exhausted());
    EXPECT_EQ(stick.frames_generated(), 3U);
}

TEST(StickEmulatorTest, RejectsImpossibleConfigurations) {
    StickConfig config;
    config.sensors = 0;
    EXPECT_THROW(make(config), std::invalid_argument);
    config.sensors = 17;
    EXPECT_THROW(make(config), std::invalid_argument);
    config.sensors = 1;
    config.samples_per_frame = 3;
    EXPECT_THROW(make(config), std::invalid_argument);
    config.samples_per_frame = 4;
    config.dialect.button_bits = {0, 1, 8};
    EXPECT_THROW(make(config), std::invalid_argument);
}

TEST(SplitBeforeFramesTest, KeepsEveryByte) {
    EXPECT_TRUE(split_before_frames({}).empty());
    const auto chunks = split_before_frames(bytes("[a][[b"));
    ASSERT_EQ(chunks.size(), 3U);
    EXPECT_EQ(text(chunks[0]), "[a]");
    EXPECT_EQ(text(chunks[1]), "[");
    EXPECT_EQ(text(chunks[2]), "[b");
}

TEST(SampleSourceTest, ConstantSourceHonoursTheLimitPerSensor) {
    SampleSource source = constant_source(SensorSample{}, 2);
    EXPECT_TRUE(source(0));
    EXPECT_TRUE(source(1));
    EXPECT_TRUE(source(0));
    EXPECT_FALSE(source(0));
    EXPECT_TRUE(source(1));
    EXPECT_FALSE(source(1));
    const std::optional<SensorSample> rest = constant_source()(3);
    ASSERT_TRUE(rest);
    EXPECT_EQ(rest->counts, (std::array<std::int16_t, 3>{0, 0, 63}));
}

TEST(SampleSourceTest, SimulatedSourceRunsOneSeededSimulatorPerSensor) {
    sim::SimConfig config;
    config.seed = 40;
    SampleSource source = simulated_source(config, 3);
    sim::SimConfig sensor2 = config;
    sensor2.seed = 42;
    sim::StrokeSimulator reference(sensor2);
    for (int i = 0; i < 3; ++i) {
        const std::optional<SensorSample> got = source(2);
        ASSERT_TRUE(got);
        const sim::SimSample want = reference.next();
        EXPECT_EQ(got->counts, want.counts);
        EXPECT_EQ(got->buttons, want.buttons);
    }
    EXPECT_FALSE(source(2));
    SampleSource copy = source;  // copies share the simulators and the budget
    EXPECT_FALSE(copy(2));
    EXPECT_TRUE(copy(0));
}

// --- dialects (Dialect): each choice changes exactly the bytes it names -----------------------

TEST(StickEmulatorDialectTest, AsciiIndexAnswersAsciiAndIgnoresRawIndices) {
    StickConfig config;
    config.sensors = 12;
    config.dialect.ascii_index = true;
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "NB"), "nB");
    EXPECT_EQ(stick.focus(), 11U);
    EXPECT_EQ(send(stick, "N3"), "n3");
    EXPECT_EQ(stick.focus(), 3U);
    EXPECT_EQ(send(stick, "N\x05"s), "");  // a raw index is not this stick's encoding
    EXPECT_EQ(stick.focus(), 3U);
    EXPECT_EQ(send(stick, "C"), "c");  // and the unanswered N left no half command behind
}

TEST(StickEmulatorDialectTest, RawIndexStickAlsoTakesAsciiDigits) {
    StickEmulator stick = make();
    EXPECT_EQ(send(stick, "N\x00"s), "n\x00"s);
    EXPECT_EQ(send(stick, "N0"), "n0");  // masked with 0x0F: what makes raw the safe first try
    EXPECT_EQ(stick.focus(), 0U);
}

TEST(StickEmulatorDialectTest, LsbFirstMasksInNAndXAndTheXReply) {
    StickConfig config;
    config.sensors = 2;
    config.dialect.mask_lsb_first = true;
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "n"), "\x00\x03\x00"s);
    EXPECT_EQ(send(stick, "X\x02\x00"s), "x\x03\x00"s);
    EXPECT_EQ(stick.burst_mask(), 0x0002U);
    const std::vector<std::string> frames = frames_of(period(stick));
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frame_mm(frames[0]) & 0x0FU, 1U);
}

TEST(StickEmulatorDialectTest, LsbFirstSamplesSwapEach16BitWordOnly) {
    StickConfig config;
    config.dialect.sample_lsb_first = true;
    config.samples_per_frame = 1;
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "r"), "z");
    send(stick, "X\x00\x01"s);
    const std::string frame = period(stick);
    ASSERT_EQ(frame.size(), 26U);
    // +1, -2, +63 in the high byte, sent low byte first: 0100 -> "0001", FE00 -> "00FE".
    EXPECT_EQ(frame.substr(9, 12), "000100FE003F");
    EXPECT_EQ(send(stick, "V"), "x\x00\x01y\x00\xFEz\x00\x3F"s);
    // K stays most significant byte first (it is binary, not a sample)
    EXPECT_EQ(send(stick, "K").substr(0, 5), "X\x00\x00\x3F\x00"s);
    // 8-bit frames have no byte order
    send(stick, "x");
    EXPECT_EQ(send(stick, "R"), "N");
    send(stick, "X\x00\x01"s);
    EXPECT_EQ(period(stick).substr(9, 6), "01FE3F");
}

TEST(StickEmulatorDialectTest, CapitalZRReply) {
    StickConfig config;
    config.dialect.r_reply = 'Z';
    StickEmulator stick = make(config);
    EXPECT_EQ(send(stick, "r"), "Z");
    EXPECT_TRUE(stick.mode16());
}

TEST(StickEmulatorDialectTest, NeedsDtrIsSilentUntilDtrIsAsserted) {
    StickConfig config;
    config.dialect.needs_dtr = true;
    StickEmulator stick = make(config);
    EXPECT_FALSE(stick.answering());
    EXPECT_EQ(send(stick, "C"), "");
    EXPECT_EQ(send(stick, "X\x00\x01"s), "");
    EXPECT_FALSE(stick.bursting());
    stick.set_dtr(true);
    EXPECT_EQ(send(stick, "C"), "c");
    send(stick, "X\x00\x01"s);
    EXPECT_EQ(frames_of(period(stick)).size(), 1U);
    stick.set_dtr(false);  // dropped while bursting: nothing more is sent
    EXPECT_EQ(period(stick), "");
    EXPECT_EQ(stick.host_bytes().size(), 8U);  // every byte is still logged
}

TEST(StickEmulatorDialectTest, ButtonScheduleSourcePressesEachButtonInTurn) {
    ButtonSchedule schedule;
    schedule.start = 2;
    schedule.hold = 2;
    schedule.release = 1;
    schedule.repeat = false;
    SampleSource source =
        button_schedule_source(constant_source(SensorSample{{0, 0, 63}, 0b111}), schedule);
    std::string seen;
    for (int i = 0; i < 20; ++i) {
        seen += static_cast<char>('0' + source(0)->buttons);
    }
    EXPECT_EQ(seen, "00110220440000000000");
    EXPECT_EQ(source(1)->buttons, 0U);  // each sensor counts on its own
}

}  // namespace
}  // namespace zstar::fake::stick_emulator_test
