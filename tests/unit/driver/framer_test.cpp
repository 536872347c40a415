// Framer: decoding of every frame kind, chunk invariance, resync, byte accounting, hostile input.
#include "zstar/driver/framer.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <iostream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::driver::framer_test {
namespace {

using Bytes = std::vector<std::uint8_t>;
using namespace std::chrono_literals;

Bytes to_bytes(std::string_view text) {
    return Bytes(text.begin(), text.end());
}

std::string hex(std::uint32_t value, int digits) {
    static constexpr std::string_view kDigits = "0123456789ABCDEF";
    std::string out(static_cast<std::size_t>(digits), '0');
    for (int i = digits - 1; i >= 0; --i) {
        out[static_cast<std::size_t>(i)] = kDigits[value & 0xFU];
        value >>= 4U;
    }
    return out;
}

/// The manage byte this project's fake sends (docs/receiver-protocol.md section 10).
std::uint8_t manage_for(std::uint8_t sensor, bool mode16, std::size_t samples) {
    const unsigned rate = samples == 1 ? 0U : (samples == 2 ? 1U : 2U);
    return static_cast<std::uint8_t>((rate << 6U) | (mode16 ? 0x20U : 0U) | (sensor & 0x0FU));
}

struct SampleIn {
    std::array<int, 3> counts{};
    std::uint8_t dd = 0x01;
};

std::string make_burst(std::uint32_t ticks,
                       std::uint8_t manage,
                       bool mode16,
                       const std::vector<SampleIn>& samples,
                       std::uint8_t status) {
    std::string out = "[" + hex(ticks, 6) + hex(manage, 2);
    for (const auto& sample : samples) {
        for (int count : sample.counts) {
            out += mode16 ? hex(static_cast<std::uint16_t>(count), 4)
                          : hex(static_cast<std::uint8_t>(count), 2);
        }
        out += hex(sample.dd, 2);
    }
    out += hex(status, 2) + "]";
    return out;
}

/// A valid burst frame with random field values.
std::string random_burst(std::mt19937& rng, bool mode16, std::size_t samples) {
    std::uniform_int_distribution<std::uint32_t> ticks(0, kTimestampModulo - 1);
    std::uniform_int_distribution<int> value(mode16 ? -32768 : -128, mode16 ? 32767 : 127);
    std::uniform_int_distribution<int> byte(0, 255);
    std::uniform_int_distribution<int> sensor(0, 15);
    std::vector<SampleIn> in(samples);
    for (auto& s : in) {
        s.counts = {value(rng), value(rng), value(rng)};
        s.dd = static_cast<std::uint8_t>(byte(rng));
    }
    return make_burst(ticks(rng),
                      manage_for(static_cast<std::uint8_t>(sensor(rng)), mode16, samples),
                      mode16,
                      in,
                      static_cast<std::uint8_t>(byte(rng)));
}

/// A readable, complete rendering of a frame, so frame lists compare with useful diffs.
std::string describe(const Frame& frame) {
    std::ostringstream out;
    if (const auto* burst = std::get_if<BurstFrame>(&frame)) {
        out << "B t=" << hex(burst->ticks, 6) << " m=" << hex(burst->manage, 2)
            << " s=" << int{burst->sensor} << " w=" << (burst->mode16 ? 16 : 8)
            << " n=" << int{burst->sample_count};
        for (std::size_t i = 0; i < burst->sample_count; ++i) {
            const auto& s = burst->samples[i];
            out << " (" << s.counts[0] << "," << s.counts[1] << "," << s.counts[2] << ","
                << int{s.data_status} << ")";
        }
        out << " ss=" << hex(burst->frame_status, 2);
    } else if (const auto* async = std::get_if<AsyncAnswer>(&frame)) {
        out << "A c=" << int{async->command} << " p=" << async->parsed
            << " r=" << int{async->result} << " i=" << int{async->sensor} << " d=";
        for (std::size_t i = 0; i < async->data_size; ++i) {
            out << hex(async->data[i], 2);
        }
    } else if (const auto* reply = std::get_if<Reply>(&frame)) {
        out << "R ";
        for (std::size_t i = 0; i < reply->size; ++i) {
            out << hex(reply->bytes[i], 2);
        }
    } else if (const auto* text = std::get_if<TextReply>(&frame)) {
        out << "T '" << text->text << "'";
    }
    return out.str();
}

std::string describe(const FramerStats& s) {
    std::ostringstream out;
    out << "in=" << s.bytes_in << " disc=" << s.bytes_discarded << " burst=" << s.burst_frames
        << " async=" << s.async_answers << " unparsed=" << s.async_unparsed
        << " replies=" << s.replies << " texts=" << s.texts << " invalid=" << s.invalid_frames
        << " trunc=" << s.truncated_frames << " resyncs=" << s.resyncs;
    return out.str();
}

std::vector<std::string> drain(Framer& framer) {
    std::vector<std::string> out;
    // Bounded so that a parser that never stops emitting fails instead of hanging.
    for (int i = 0; i < 10'000'000; ++i) {
        auto frame = framer.next();
        if (!frame) {
            break;
        }
        out.push_back(describe(*frame));
    }
    return out;
}

std::vector<Frame> drain_frames(Framer& framer) {
    std::vector<Frame> out;
    while (auto frame = framer.next()) {
        out.push_back(std::move(*frame));
    }
    return out;
}

void feed(Framer& framer, std::string_view text) {
    framer.feed(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text.data()),
                                              text.size()));
}

void feed(Framer& framer, const Bytes& bytes) {
    framer.feed(std::span<const std::uint8_t>(bytes));
}

struct Result {
    std::vector<std::string> frames;
    std::string stats;
    std::size_t buffered = 0;
};

Result one_shot(const Bytes& data,
                const std::optional<ReplySpec>& spec = std::nullopt,
                FramerConfig config = {}) {
    // The reference run must not overflow: a single feed larger than the cap drops its head.
    config.max_buffered_bytes = std::max(config.max_buffered_bytes, data.size());
    Framer framer(config);
    if (spec) {
        framer.expect_reply(*spec);
    }
    feed(framer, data);
    Result result{drain(framer), {}, 0};
    result.stats = describe(framer.stats());
    result.buffered = framer.buffered();
    return result;
}

/// Feeds `data` in the pieces delimited by `cuts` (ascending offsets), draining after each.
Result pieces(const Bytes& data,
              const std::vector<std::size_t>& cuts,
              const std::optional<ReplySpec>& spec = std::nullopt,
              FramerConfig config = {}) {
    Framer framer(config);
    if (spec) {
        framer.expect_reply(*spec);
    }
    Result result;
    std::size_t begin = 0;
    auto take = [&](std::size_t end) {
        framer.feed(std::span<const std::uint8_t>(data.data() + begin, end - begin));
        auto frames = drain(framer);
        result.frames.insert(result.frames.end(), frames.begin(), frames.end());
        begin = end;
    };
    for (std::size_t cut : cuts) {
        take(cut);
    }
    take(data.size());
    result.stats = describe(framer.stats());
    result.buffered = framer.buffered();
    return result;
}

/// Bytes a frame occupied on the wire, when its content determines that.
std::optional<std::size_t> wire_size(const Frame& frame) {
    if (const auto* burst = std::get_if<BurstFrame>(&frame)) {
        return std::size_t{12} + std::size_t{burst->sample_count} * (burst->mode16 ? 14U : 8U);
    }
    if (const auto* async = std::get_if<AsyncAnswer>(&frame)) {
        if (async->parsed) {
            return std::size_t{7} + 2U * async->data_size;
        }
        return std::nullopt;
    }
    if (const auto* reply = std::get_if<Reply>(&frame)) {
        return reply->size;
    }
    return std::get<TextReply>(frame).text.size();
}

// --- Decoding -------------------------------------------------------------------------------

TEST(FramerTest, DecodesManual8BitExampleAt120Hz) {
    Framer framer;
    feed(framer, "[414AA08001FF150101FF150101FF150102FF130100]");
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 1U);
    const auto& burst = std::get<BurstFrame>(frames[0]);
    EXPECT_EQ(burst.ticks, 0x414AA0U);
    EXPECT_EQ(burst.manage, 0x80);
    EXPECT_EQ(burst.sensor, 0);
    EXPECT_FALSE(burst.mode16);
    ASSERT_EQ(burst.sample_count, 4);
    for (std::size_t i = 0; i < 3; ++i) {
        EXPECT_EQ(burst.samples[i].counts, (std::array<std::int16_t, 3>{1, -1, 21}));
        EXPECT_EQ(burst.samples[i].data_status, 0x01);
    }
    EXPECT_EQ(burst.samples[3].counts, (std::array<std::int16_t, 3>{2, -1, 19}));
    EXPECT_EQ(burst.samples[3].data_status, 0x01);
    EXPECT_EQ(burst.frame_status, 0x00);
    EXPECT_EQ(framer.stats().burst_frames, 1U);
    EXPECT_EQ(framer.stats().bytes_discarded, 0U);
    EXPECT_EQ(framer.buffered(), 0U);
}

TEST(FramerTest, DecodesThirdParty8BitExampleAt30Hz) {
    Framer framer;
    feed(framer,
         "[7427C90000001501"
         "00]");
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 1U);
    const auto& burst = std::get<BurstFrame>(frames[0]);
    EXPECT_EQ(burst.ticks, 0x7427C9U);
    EXPECT_EQ(burst.manage, 0x00);
    EXPECT_EQ(burst.sample_count, 1);
    EXPECT_EQ(burst.samples[0].counts, (std::array<std::int16_t, 3>{0, 0, 21}));
    EXPECT_EQ(burst.samples[0].data_status, 0x01);
    EXPECT_EQ(burst.frame_status, 0x00);
}

TEST(FramerTest, DecodesManual16BitExample) {
    Framer framer;
    feed(framer, "[BBBCDCA0D0001400400000D6002C00410000D9002D003D0000E1002F003D000020]");
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 1U);
    const auto& burst = std::get<BurstFrame>(frames[0]);
    EXPECT_EQ(burst.ticks, 0xBBBCDCU);
    EXPECT_EQ(burst.manage, 0xA0);
    EXPECT_EQ(burst.sensor, 0);
    EXPECT_TRUE(burst.mode16);
    ASSERT_EQ(burst.sample_count, 4);
    // Signed, MSB first: 0xD000 = -12288 (high byte -48), 0x1400 = 5120, 0x4000 = 16384.
    EXPECT_EQ(burst.samples[0].counts, (std::array<std::int16_t, 3>{-12288, 0x1400, 0x4000}));
    EXPECT_EQ(
        burst.samples[1].counts,
        (std::array<std::int16_t, 3>{static_cast<std::int16_t>(0xD600 - 0x10000), 0x2C00, 0x4100}));
    EXPECT_EQ(
        burst.samples[2].counts,
        (std::array<std::int16_t, 3>{static_cast<std::int16_t>(0xD900 - 0x10000), 0x2D00, 0x3D00}));
    EXPECT_EQ(
        burst.samples[3].counts,
        (std::array<std::int16_t, 3>{static_cast<std::int16_t>(0xE100 - 0x10000), 0x2F00, 0x3D00}));
    EXPECT_EQ(burst.samples[0].counts[0] / 256, -48);
    for (const auto& s : burst.samples) {
        EXPECT_EQ(s.data_status, 0x00);
    }
    EXPECT_EQ(burst.frame_status, 0x20);
}

struct LayoutCase {
    bool mode16;
    std::size_t samples;
    std::size_t length;
};

class FramerLayoutTest : public ::testing::TestWithParam<LayoutCase> {};

TEST_P(FramerLayoutTest, DecodesEveryFieldOfTheLayout) {
    const auto param = GetParam();
    const int lo = param.mode16 ? -32768 : -128;
    const int hi = param.mode16 ? 32767 : 127;
    std::vector<SampleIn> in;
    for (std::size_t i = 0; i < param.samples; ++i) {
        in.push_back({{lo + static_cast<int>(i), hi - static_cast<int>(i), -1},
                      static_cast<std::uint8_t>(0xA0 + i)});
    }
    const std::uint8_t manage = manage_for(11, param.mode16, param.samples);
    const std::string wire = make_burst(0xFEDCBA, manage, param.mode16, in, 0x5A);
    ASSERT_EQ(wire.size(), param.length);
    Framer framer;
    feed(framer, wire);
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 1U);
    const auto& burst = std::get<BurstFrame>(frames[0]);
    EXPECT_EQ(burst.ticks, 0xFEDCBAU);
    EXPECT_EQ(burst.manage, manage);
    EXPECT_EQ(burst.sensor, 11);
    EXPECT_EQ(burst.mode16, param.mode16);
    EXPECT_EQ(burst.sample_count, param.samples);
    for (std::size_t i = 0; i < param.samples; ++i) {
        for (std::size_t axis = 0; axis < 3; ++axis) {
            EXPECT_EQ(burst.samples[i].counts[axis], in[i].counts[axis]) << i << "/" << axis;
        }
        EXPECT_EQ(burst.samples[i].data_status, in[i].dd);
    }
    EXPECT_EQ(burst.frame_status, 0x5A);
    EXPECT_EQ(wire_size(frames[0]), param.length);
}

INSTANTIATE_TEST_SUITE_P(AllLayouts,
                         FramerLayoutTest,
                         ::testing::Values(LayoutCase{false, 1, 20},
                                           LayoutCase{false, 2, 28},
                                           LayoutCase{false, 4, 44},
                                           LayoutCase{true, 1, 26},
                                           LayoutCase{true, 2, 40},
                                           LayoutCase{true, 4, 68}));

TEST(FramerTest, DecodesAsyncAnswer) {
    Framer framer;
    feed(framer, "{g0003}{j00051122334455667788}{>FF0F}");
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 3U);
    const auto& g = std::get<AsyncAnswer>(frames[0]);
    EXPECT_EQ(g.command, 'g');
    EXPECT_TRUE(g.parsed);
    EXPECT_EQ(g.result, 0x00);
    EXPECT_EQ(g.sensor, 0x03);
    EXPECT_EQ(g.data_size, 0);
    const auto& j = std::get<AsyncAnswer>(frames[1]);
    EXPECT_EQ(j.command, 'j');
    EXPECT_TRUE(j.parsed);
    EXPECT_EQ(j.sensor, 0x05);
    ASSERT_EQ(j.data_size, 8);
    EXPECT_EQ(j.data,
              (std::array<std::uint8_t, 8>{0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88}));
    const auto& gt = std::get<AsyncAnswer>(frames[2]);
    EXPECT_EQ(gt.command, '>');
    EXPECT_EQ(gt.result, 0xFF);
    EXPECT_EQ(gt.sensor, 0x0F);
    EXPECT_EQ(framer.stats().async_answers, 3U);
    EXPECT_EQ(framer.stats().async_unparsed, 0U);
}

TEST(FramerTest, DecodesAsyncReadAnswerOfEveryDataLength) {
    for (std::size_t n = 1; n <= 8; ++n) {
        std::string wire = "{j01" + hex(static_cast<std::uint32_t>(n), 2);
        for (std::size_t i = 0; i < n; ++i) {
            wire += hex(static_cast<std::uint32_t>(0xC0 + i), 2);
        }
        wire += "}";
        ASSERT_EQ(wire.size(), 7 + 2 * n);
        Framer framer;
        feed(framer, wire);
        auto frames = drain_frames(framer);
        ASSERT_EQ(frames.size(), 1U) << wire;
        const auto& a = std::get<AsyncAnswer>(frames[0]);
        EXPECT_TRUE(a.parsed) << wire;
        EXPECT_EQ(a.result, 0x01);
        EXPECT_EQ(a.sensor, n);
        ASSERT_EQ(a.data_size, n);
        for (std::size_t i = 0; i < n; ++i) {
            EXPECT_EQ(a.data[i], 0xC0 + i);
        }
    }
}

TEST(FramerTest, ConsumesOtherBracedTextWholeAsUnparsedAsync) {
    // Even length, too many data bytes, lower-case hex, too short, empty, binary body.
    const std::vector<std::string> bodies = {"{g000}",
                                             "{j000011223344556677889900}",
                                             "{g00ab}",
                                             "{g}",
                                             "{}",
                                             std::string("{\x01\xFF\x80}", 5),
                                             "{ 0000}"};
    for (const auto& body : bodies) {
        Framer framer;
        feed(framer, body + "{k0000}");
        auto frames = drain_frames(framer);
        ASSERT_EQ(frames.size(), 2U) << body;
        const auto& a = std::get<AsyncAnswer>(frames[0]);
        EXPECT_FALSE(a.parsed) << body;
        EXPECT_EQ(a.command, body.size() >= 3 ? body[1] : 0) << body;
        EXPECT_TRUE(std::get<AsyncAnswer>(frames[1]).parsed);
        EXPECT_EQ(framer.stats().async_answers, 2U);
        EXPECT_EQ(framer.stats().async_unparsed, 1U);
        EXPECT_EQ(framer.stats().bytes_discarded, 0U) << body;
    }
}

TEST(FramerTest, TreatsBraceLongerThanLimitAsGarbage) {
    FramerConfig config;
    config.max_async_bytes = 16;
    Framer framer(config);
    const std::string too_long = "{j00" + std::string(20, '1') + "}";  // 25 bytes > 16
    feed(framer, too_long + "{g0000}");
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_TRUE(std::get<AsyncAnswer>(frames[0]).parsed);
    EXPECT_EQ(framer.stats().bytes_discarded, too_long.size());
    EXPECT_EQ(framer.stats().truncated_frames, 1U);
    EXPECT_EQ(framer.stats().async_unparsed, 0U);

    // With the default (32) the same answer is skipped whole as unparsed.
    Framer lenient;
    feed(lenient, too_long + "{g0000}");
    EXPECT_EQ(drain(lenient).size(), 2U);
    EXPECT_EQ(lenient.stats().async_unparsed, 1U);
    EXPECT_EQ(lenient.stats().bytes_discarded, 0U);
}

TEST(FramerTest, AcceptsStdByteInput) {
    const std::string wire = "[7427C9000000150100]";
    std::vector<std::byte> bytes;
    for (char c : wire) {
        bytes.push_back(static_cast<std::byte>(c));
    }
    Framer framer;
    framer.feed(std::span<const std::byte>(bytes));
    EXPECT_EQ(drain(framer).size(), 1U);
}

// --- Manage byte and alphabet ----------------------------------------------------------------

TEST(FramerTest, StrictManageByteRejectsContradictingLayout) {
    const std::vector<SampleIn> four(4);
    const std::vector<SampleIn> one(1);
    const std::vector<std::string> bad = {
        make_burst(1, 0x00, false, four, 0),  // rate says 1 sample, length says 4
        make_burst(1, 0x40, false, four, 0),  // rate says 2
        make_burst(1, 0xC0, false, four, 0),  // rate 11 is undefined
        make_burst(1, 0xA0, false, four, 0),  // 16-bit flag on an 8-bit frame
        make_burst(1, 0x80, true, four, 0),   // 8-bit flag on a 16-bit frame
        make_burst(1, 0x80, false, one, 0),   // rate says 4, length says 1
    };
    for (const auto& wire : bad) {
        Framer strict;
        feed(strict, wire);
        EXPECT_TRUE(drain(strict).empty()) << wire;
        EXPECT_EQ(strict.stats().invalid_frames, 1U) << wire;
        EXPECT_EQ(strict.stats().bytes_discarded, wire.size()) << wire;

        FramerConfig config;
        config.strict_manage_byte = false;
        Framer lenient(config);
        feed(lenient, wire);
        auto frames = drain_frames(lenient);
        ASSERT_EQ(frames.size(), 1U) << wire;
        const auto& burst = std::get<BurstFrame>(frames[0]);
        // The layout comes from the length; the manage byte is reported raw.
        EXPECT_EQ(burst.sample_count, wire.size() == 44 || wire.size() == 68 ? 4 : 1);
        EXPECT_EQ(burst.mode16, wire.size() == 68);
        EXPECT_EQ(lenient.stats().invalid_frames, 0U);
    }
}

TEST(FramerTest, StrictManageByteIgnoresBitFourAndSensorNibble) {
    Framer framer;
    feed(framer, make_burst(1, 0x9F, false, std::vector<SampleIn>(4), 0));
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(std::get<BurstFrame>(frames[0]).sensor, 15);
}

TEST(FramerTest, RejectsLowerCaseHexAsInvalid) {
    Framer framer;
    const std::string lower = "[414aa08001ff150101ff150101ff150102ff130100]";
    const std::string good = "[414AA08001FF150101FF150101FF150102FF130100]";
    feed(framer, lower + good);
    auto frames = drain(framer);
    EXPECT_EQ(frames.size(), 1U);
    EXPECT_EQ(framer.stats().invalid_frames, 1U);
    EXPECT_EQ(framer.stats().bytes_discarded, lower.size());
}

TEST(FramerTest, RejectsEveryOtherClosedLength) {
    // ']' after every number of hex digits; only the six layout lengths may be accepted.
    const std::string digits(80, '0');
    for (std::size_t length = 2; length <= 70; ++length) {
        FramerConfig config;
        config.strict_manage_byte = false;
        Framer framer(config);
        const std::string wire = "[" + digits.substr(0, length - 2) + "]";
        feed(framer, wire);
        const auto frames = drain(framer);
        const bool valid = length == 20 || length == 28 || length == 44 || length == 26 ||
                           length == 40 || length == 68;
        EXPECT_EQ(frames.size(), valid ? 1U : 0U) << length;
        if (length <= 68) {
            EXPECT_EQ(framer.stats().invalid_frames, valid ? 0U : 1U) << length;
        }
        EXPECT_EQ(framer.stats().bytes_in,
                  framer.stats().bytes_discarded + (valid ? length : 0U) + framer.buffered());
    }
}

// --- Chunk invariance -----------------------------------------------------------------------

struct Scenario {
    std::string name;
    std::string wire;
    std::optional<ReplySpec> spec;
};

std::vector<Scenario> single_frame_scenarios() {
    std::mt19937 rng(7);
    std::vector<Scenario> out;
    for (bool mode16 : {false, true}) {
        for (std::size_t n : {1U, 2U, 4U}) {
            out.push_back({"burst" + std::to_string(mode16 ? 16 : 8) + "x" + std::to_string(n),
                           random_burst(rng, mode16, n),
                           std::nullopt});
        }
    }
    out.push_back({"async", "{g0003}", std::nullopt});
    out.push_back({"async-read", "{j000411223344}", std::nullopt});
    out.push_back({"async-unparsed", "{Hello, world}", std::nullopt});
    out.push_back({"reply", "h\x12\x34", ReplySpec::with_lead(3, {'h'})});
    out.push_back({"reply-after-burst",
                   random_burst(rng, false, 4) + std::string("\x03\x04", 2),
                   ReplySpec::data(2, 0x0F)});
    out.push_back({"text", "ZSTAR3 fw 1.2 [build 7]\r\n", ReplySpec::free_text(64)});
    out.push_back(
        {"text-then-burst", "abc\x01" + random_burst(rng, true, 2), ReplySpec::free_text(64)});
    return out;
}

TEST(FramerTest, SplitAtEveryOffsetMatchesOneShot) {
    for (const auto& scenario : single_frame_scenarios()) {
        SCOPED_TRACE(scenario.name);
        const Bytes data = to_bytes(scenario.wire);
        const Result expected = one_shot(data, scenario.spec);
        ASSERT_FALSE(expected.frames.empty());
        EXPECT_EQ(expected.buffered, 0U);
        for (std::size_t cut = 0; cut <= data.size(); ++cut) {
            const Result got = pieces(data, {cut}, scenario.spec);
            EXPECT_EQ(got.frames, expected.frames) << "cut " << cut;
            EXPECT_EQ(got.stats, expected.stats) << "cut " << cut;
        }
    }
}

TEST(FramerTest, SplitInThreeAtEveryPairOfOffsetsMatchesOneShot) {
    for (const auto& scenario : single_frame_scenarios()) {
        SCOPED_TRACE(scenario.name);
        const Bytes data = to_bytes(scenario.wire);
        const Result expected = one_shot(data, scenario.spec);
        for (std::size_t a = 0; a <= data.size(); ++a) {
            for (std::size_t b = a; b <= data.size(); ++b) {
                const Result got = pieces(data, {a, b}, scenario.spec);
                ASSERT_EQ(got.frames, expected.frames) << a << "," << b;
                ASSERT_EQ(got.stats, expected.stats) << a << "," << b;
            }
        }
    }
}

/// A long stream of every kind of unit: valid frames of each layout, async answers, garbage,
/// truncated frames, lower-case and bad-length frames.
Bytes mixed_stream(std::uint32_t seed, std::size_t units) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> kind(0, 11);
    std::uniform_int_distribution<int> byte(0, 255);
    std::uniform_int_distribution<int> small(0, 40);
    std::string out;
    for (std::size_t u = 0; u < units; ++u) {
        switch (kind(rng)) {
            case 0:
            case 1:
            case 2:
                out += random_burst(rng, false, 4);
                break;
            case 3:
                out += random_burst(rng, byte(rng) % 2 == 0, 1U << (byte(rng) % 3));
                break;
            case 4:
                out += random_burst(rng, true, 4);
                break;
            case 5:
                out += "{g" + hex(static_cast<std::uint32_t>(byte(rng)), 2) + "00}";
                break;
            case 6:
                out += "{j0001" + hex(static_cast<std::uint32_t>(byte(rng)), 2) + "}";
                break;
            case 7:
                out += "{odd body}";
                break;
            case 8: {  // random garbage
                const int n = small(rng);
                for (int i = 0; i < n; ++i) {
                    out += static_cast<char>(byte(rng));
                }
                break;
            }
            case 9: {  // truncated frame
                const std::string frame = random_burst(rng, byte(rng) % 2 == 0, 4);
                out += frame.substr(0, static_cast<std::size_t>(byte(rng)) % (frame.size() - 1));
                break;
            }
            case 10: {  // lower-case hex inside an otherwise valid frame
                std::string frame = random_burst(rng, false, 4);
                frame[5] = 'c';
                out += frame;
                break;
            }
            default:
                out += "[0123456789]";
                break;
        }
    }
    return to_bytes(out);
}

TEST(FramerTest, RandomChunkingMatchesOneShot) {
    const Bytes data = mixed_stream(42, 2000);
    const Result expected = one_shot(data);
    ASSERT_GT(expected.frames.size(), 1000U);
    for (std::uint32_t seed = 1; seed <= 100; ++seed) {
        std::mt19937 rng(seed);
        // Small chunks for most seeds, up to 4096 for some, as USB CDC delivers.
        const std::size_t max_chunk = seed % 4 == 0 ? 4096 : (seed % 4 == 1 ? 3 : 80);
        std::uniform_int_distribution<std::size_t> chunk(1, max_chunk);
        std::vector<std::size_t> cuts;
        for (std::size_t pos = chunk(rng); pos < data.size(); pos += chunk(rng)) {
            cuts.push_back(pos);
        }
        const Result got = pieces(data, cuts);
        ASSERT_EQ(got.frames, expected.frames) << "seed " << seed;
        ASSERT_EQ(got.stats, expected.stats) << "seed " << seed;
        ASSERT_EQ(got.buffered, expected.buffered) << "seed " << seed;
    }
}

TEST(FramerTest, ByteAtATimeMatchesOneShot) {
    const Bytes data = mixed_stream(9, 1000);
    std::vector<std::size_t> cuts;
    for (std::size_t i = 1; i < data.size(); ++i) {
        cuts.push_back(i);
    }
    const Result expected = one_shot(data);
    const Result got = pieces(data, cuts);
    EXPECT_EQ(got.frames, expected.frames);
    EXPECT_EQ(got.stats, expected.stats);
}

// --- Byte accounting ------------------------------------------------------------------------

// Invariant: bytes_in == bytes of emitted frames + bytes_discarded + buffered(), after every call.
// Each frame's size is taken from its content where the content fixes it (burst, parsed async,
// reply, text) and from the framer's counters only for unparsed `{...}`, whose bounds are checked.
TEST(FramerTest, AccountsForEveryByteFed) {
    for (std::uint32_t seed = 1; seed <= 30; ++seed) {
        const Bytes data = mixed_stream(seed, 500);
        std::mt19937 rng(seed);
        std::uniform_int_distribution<std::size_t> chunk(1, 100);
        Framer framer;
        std::uint64_t emitted = 0;
        for (std::size_t pos = 0; pos < data.size();) {
            const std::size_t n = std::min(chunk(rng), data.size() - pos);
            framer.feed(std::span<const std::uint8_t>(data.data() + pos, n));
            pos += n;
            for (;;) {
                const std::uint64_t discarded_before = framer.stats().bytes_discarded;
                const std::size_t buffered_before = framer.buffered();
                auto frame = framer.next();
                const std::uint64_t discarded = framer.stats().bytes_discarded - discarded_before;
                const std::uint64_t consumed = buffered_before - framer.buffered();
                if (!frame) {
                    ASSERT_EQ(consumed, discarded);
                    break;
                }
                const std::uint64_t size = consumed - discarded;
                if (auto known = wire_size(*frame)) {
                    ASSERT_EQ(size, *known) << describe(*frame);
                } else {
                    ASSERT_GE(size, 2U);
                    ASSERT_LE(size, FramerConfig{}.max_async_bytes);
                }
                emitted += size;
            }
            ASSERT_EQ(framer.stats().bytes_in,
                      emitted + framer.stats().bytes_discarded + framer.buffered());
        }
    }
}

TEST(FramerTest, AccountsForPendingReplyAndText) {
    Framer framer;
    framer.expect_reply(ReplySpec::free_text(100));
    feed(framer, "partial text");
    EXPECT_TRUE(drain(framer).empty());
    // A partial text stays buffered until it completes, so the invariant holds mid-text.
    EXPECT_EQ(framer.buffered(), 12U);
    EXPECT_EQ(framer.stats().bytes_in, framer.stats().bytes_discarded + framer.buffered());
    // A new expectation first returns the abandoned partial text.
    framer.expect_reply(ReplySpec::with_lead(2, {'n'}));
    feed(framer, "n");
    EXPECT_EQ(drain(framer), std::vector<std::string>{"T 'partial text'"});
    EXPECT_TRUE(framer.reply_pending());
    EXPECT_EQ(framer.buffered(), 1U);
    EXPECT_EQ(framer.stats().bytes_in, 12U + framer.stats().bytes_discarded + framer.buffered());
}

// --- Resync ---------------------------------------------------------------------------------

Bytes random_garbage(std::mt19937& rng, std::size_t size, std::string_view alphabet) {
    std::uniform_int_distribution<int> byte(0, 255);
    std::uniform_int_distribution<std::size_t> pick(0, alphabet.empty() ? 0 : alphabet.size() - 1);
    Bytes out(size);
    for (auto& b : out) {
        b = alphabet.empty() ? static_cast<std::uint8_t>(byte(rng))
                             : static_cast<std::uint8_t>(alphabet[pick(rng)]);
    }
    return out;
}

TEST(FramerTest, ResyncsAfterGarbage) {
    // Full-range bytes, and the frame alphabet that stresses the structure checks.
    const std::vector<std::string_view> alphabets = {"", "0123456789ABCDEF[]{}\r\n", "[]{}"};
    std::mt19937 rng(1234);
    std::uniform_int_distribution<std::size_t> length(0, 300);
    int trials = 0;
    for (const auto alphabet : alphabets) {
        for (int trial = 0; trial < 1500; ++trial) {
            const std::size_t size = trial % 100 == 0 ? 64 * 1024 : length(rng);
            Bytes data = random_garbage(rng, size, alphabet);
            const std::string first = random_burst(rng, trial % 2 == 0, 4);
            const std::string second = trial % 3 == 0 ? "{g0000}" : random_burst(rng, false, 1);
            data.insert(data.end(), first.begin(), first.end());
            data.insert(data.end(), second.begin(), second.end());
            const Result got = one_shot(data);
            ASSERT_GE(got.frames.size(), 2U) << trial;
            Framer reference;
            feed(reference, first + second);
            const auto want = drain(reference);
            ASSERT_EQ(got.frames[got.frames.size() - 2], want[0]) << "trial " << trial;
            ASSERT_EQ(got.frames.back(), want[1]) << "trial " << trial;
            EXPECT_EQ(got.buffered, 0U);
            ++trials;
        }
    }
    EXPECT_EQ(trials, 4500);
}

TEST(FramerTest, LosesAtMostTheFrameThatStraddlesASplice) {
    // Truncate a frame at every point and splice the next frame on: the next one always survives.
    std::mt19937 rng(5);
    for (bool mode16 : {false, true}) {
        const std::string victim = random_burst(rng, mode16, 4);
        const std::string next = random_burst(rng, !mode16, 2);
        for (std::size_t cut = 0; cut < victim.size(); ++cut) {
            Framer framer;
            feed(framer, victim.substr(0, cut) + next);
            const auto frames = drain(framer);
            ASSERT_EQ(frames.size(), 1U) << cut;
            EXPECT_EQ(framer.stats().truncated_frames, cut > 0 ? 1U : 0U) << cut;
            EXPECT_EQ(framer.stats().bytes_discarded, cut) << cut;
        }
    }
}

TEST(FramerTest, DropsTruncatedFrameAndRestartsAtInterruptingByte) {
    const std::string good = "[414AA08001FF150101FF150101FF150102FF130100]";
    {
        Framer framer;  // interrupted by '['
        feed(framer, "[414AA080" + good);
        EXPECT_EQ(drain(framer).size(), 1U);
        EXPECT_EQ(framer.stats().truncated_frames, 1U);
        EXPECT_EQ(framer.stats().bytes_discarded, 9U);
        EXPECT_EQ(framer.stats().resyncs, 1U);
    }
    {
        Framer framer;  // interrupted by '{'
        feed(framer, "[414AA080{g0000}");
        auto frames = drain_frames(framer);
        ASSERT_EQ(frames.size(), 1U);
        EXPECT_TRUE(std::get<AsyncAnswer>(frames[0]).parsed);
        EXPECT_EQ(framer.stats().truncated_frames, 1U);
    }
    {
        Framer framer;  // interrupted by an illegal byte, which is then garbage
        feed(framer, "[414AA080\r\n" + good);
        EXPECT_EQ(drain(framer).size(), 1U);
        EXPECT_EQ(framer.stats().truncated_frames, 1U);
        EXPECT_EQ(framer.stats().bytes_discarded, 11U);
        EXPECT_EQ(framer.stats().resyncs, 1U);
    }
    {
        Framer framer;  // an async answer interrupted by a burst frame
        feed(framer, "{g00" + good);
        EXPECT_EQ(drain(framer).size(), 1U);
        EXPECT_EQ(framer.stats().truncated_frames, 1U);
        EXPECT_EQ(framer.stats().bytes_discarded, 4U);
    }
}

TEST(FramerTest, CountsOneResyncPerRunOfDiscardedBytes) {
    const std::string good = "[7427C9000000150100]";
    Framer framer;
    feed(framer, "xx[12[" + good + "zz" + good + good + "[]");
    feed(framer, std::string_view("junk"));
    feed(framer, good);
    EXPECT_EQ(drain(framer).size(), 4U);
    // "xx[12[" one run, "zz" another, "[]junk" a third (spread over two feeds).
    EXPECT_EQ(framer.stats().resyncs, 3U);
    EXPECT_EQ(framer.stats().invalid_frames, 1U);
    EXPECT_EQ(framer.stats().truncated_frames, 2U);
    EXPECT_EQ(framer.stats().bytes_discarded, 6U + 2U + 6U);
}

TEST(FramerTest, WaitsForIncompleteFrameWithoutDiscarding) {
    Framer framer;
    feed(framer, "[414AA08001FF1501");
    EXPECT_FALSE(framer.next().has_value());
    EXPECT_EQ(framer.buffered(), 17U);
    EXPECT_EQ(framer.stats().bytes_discarded, 0U);
    feed(framer, "01FF150101FF150102FF130100]");
    EXPECT_EQ(drain(framer).size(), 1U);
    EXPECT_EQ(framer.buffered(), 0U);
}

TEST(FramerTest, ResetDiscardsBufferedBytesAndExpectation) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(2, {'n'}));
    feed(framer, "[414AA080");
    EXPECT_FALSE(framer.next().has_value());
    framer.reset();
    EXPECT_FALSE(framer.reply_pending());
    EXPECT_EQ(framer.buffered(), 0U);
    EXPECT_EQ(framer.stats().bytes_discarded, 9U);
    feed(framer, "n\x01[7427C9000000150100]");
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);  // 'n' is garbage again: no reply expected any more
    EXPECT_EQ(frames[0].substr(0, 1), "B");
    EXPECT_EQ(framer.stats().bytes_in, 9U + 22U);
}

// --- Hostile input --------------------------------------------------------------------------

/// Feeds `data` one shot and in 1..7-byte pieces; checks accounting and the time taken.
void expect_fast_and_accounted(const Bytes& data, FramerConfig config = {}) {
    const auto start = std::chrono::steady_clock::now();
    for (int mode = 0; mode < 2; ++mode) {
        Framer framer(config);
        if (mode == 0) {
            feed(framer, data);
            drain(framer);
        } else {
            for (std::size_t pos = 0; pos < data.size();) {
                const std::size_t n = std::min<std::size_t>(1 + pos % 7, data.size() - pos);
                framer.feed(std::span<const std::uint8_t>(data.data() + pos, n));
                drain(framer);
                pos += n;
            }
        }
        const auto& s = framer.stats();
        EXPECT_EQ(s.bytes_in, data.size());
        EXPECT_LE(framer.buffered(), std::max<std::size_t>(config.max_async_bytes, 68));
        EXPECT_LE(s.bytes_discarded + framer.buffered(), s.bytes_in);
    }
    // Generous even for a sanitizer build: quadratic behaviour would take far longer.
    EXPECT_LT(std::chrono::steady_clock::now() - start, 2s);
}

TEST(FramerTest, HostileCloseBracketAtEveryPositionFinishesFast) {
    std::string data;
    for (std::size_t n = 0; data.size() < 256 * 1024; n = (n + 1) % 80) {
        data += "[" + std::string(n, 'A') + "]";
    }
    expect_fast_and_accounted(to_bytes(data));
    data.clear();
    for (std::size_t n = 0; data.size() < 256 * 1024; n = (n + 1) % 80) {
        data += "{" + std::string(n, 'A') + "}";
    }
    expect_fast_and_accounted(to_bytes(data));
}

TEST(FramerTest, HostileInputWithoutDelimitersFinishesFast) {
    std::mt19937 rng(3);
    Bytes data = random_garbage(rng, 64 * 1024, "");
    for (auto& b : data) {
        if (b == '[' || b == '{') {
            b = 'x';
        }
    }
    expect_fast_and_accounted(data);
    Framer framer;
    feed(framer, data);
    EXPECT_TRUE(drain(framer).empty());
    EXPECT_EQ(framer.stats().bytes_discarded, data.size());
    EXPECT_EQ(framer.stats().resyncs, 1U);
    EXPECT_EQ(framer.buffered(), 0U);
    expect_fast_and_accounted(Bytes(1024 * 1024, '0'));  // hex digits only
}

TEST(FramerTest, HostileOpenFloodsFinishFast) {
    for (char open : {'[', '{'}) {
        const Bytes data(256 * 1024, static_cast<std::uint8_t>(open));
        expect_fast_and_accounted(data);
        FramerConfig config;
        config.max_buffered_bytes = data.size();
        Framer framer(config);
        feed(framer, data);
        EXPECT_TRUE(drain(framer).empty());
        EXPECT_EQ(framer.stats().truncated_frames, data.size() - 1);
        EXPECT_EQ(framer.buffered(), 1U);  // the last start may still become a frame
    }
    // Starts followed by the longest runs that can still become a frame.
    std::string data;
    while (data.size() < 256 * 1024) {
        data += "[" + std::string(67, 'F') + "{" + std::string(31, '0');
    }
    expect_fast_and_accounted(to_bytes(data));
}

TEST(FramerTest, HostileLargeAsyncLimitStaysLinear) {
    FramerConfig config;
    config.max_async_bytes = 60'000;
    std::string data;
    while (data.size() < 512 * 1024) {
        data += "{" + std::string(59'990, 'z');
    }
    expect_fast_and_accounted(to_bytes(data), config);
}

TEST(FramerTest, CapsBufferedBytesAndCountsOverflow) {
    FramerConfig config;
    config.max_buffered_bytes = 1024;
    const std::string good = "[7427C9000000150100]";
    std::string data;
    while (data.size() < 10 * 1024) {
        data += good;
    }
    {
        Framer framer(config);
        feed(framer, data);  // one feed larger than the cap
        EXPECT_LE(framer.buffered(), 1024U);
        const auto frames = drain(framer);
        EXPECT_EQ(frames.size() * good.size() + framer.stats().bytes_discarded + framer.buffered(),
                  framer.stats().bytes_in);
        EXPECT_GE(frames.size(), 1024 / good.size() - 1);
    }
    {
        Framer framer(config);  // many small feeds, never drained
        for (std::size_t pos = 0; pos < data.size(); pos += 100) {
            feed(framer, std::string_view(data).substr(pos, 100));
            EXPECT_LE(framer.buffered(), 1024U);
        }
        const auto frames = drain(framer);
        EXPECT_EQ(frames.size() * good.size() + framer.stats().bytes_discarded + framer.buffered(),
                  framer.stats().bytes_in);
    }
    {
        Framer framer;  // the default cap, filled exactly
        const Bytes full(FramerConfig{}.max_buffered_bytes, 'x');
        feed(framer, full);
        feed(framer, good);
        const auto frames = drain(framer);
        ASSERT_EQ(frames.size(), 1U);
        EXPECT_EQ(framer.stats().bytes_discarded, full.size());
    }
}

TEST(FramerTest, AdversarialAlphabetAcceptsOnlyPlausibleFrames) {
    std::mt19937 rng(77);
    const Bytes data = random_garbage(rng, 1024 * 1024, "0123456789ABCDEF[]{}\r\n");
    Framer framer;
    feed(framer, data);
    std::size_t accepted = 0;
    for (const auto& frame : drain_frames(framer)) {
        if (const auto* burst = std::get_if<BurstFrame>(&frame)) {
            ++accepted;
            EXPECT_LE(burst->sensor, 15);
            EXPECT_TRUE(burst->sample_count == 1 || burst->sample_count == 2 ||
                        burst->sample_count == 4);
            const unsigned rate = burst->manage >> 6U;
            EXPECT_EQ(1U << rate, burst->sample_count);
            EXPECT_EQ((burst->manage & 0x20U) != 0, burst->mode16);
        }
    }
    RecordProperty("accepted_bursts", static_cast<int>(accepted));
    EXPECT_EQ(framer.stats().bytes_in, data.size());
}

TEST(FramerTest, RandomBytesYieldNoBurstFramesAndReportThroughput) {
    std::mt19937 rng(99);
    const Bytes data = random_garbage(rng, 8 * 1024 * 1024, "");
    Framer framer;
    const auto start = std::chrono::steady_clock::now();
    std::size_t parsed_async = 0;
    for (std::size_t pos = 0; pos < data.size(); pos += 4096) {
        framer.feed(std::span<const std::uint8_t>(data.data() + pos,
                                                  std::min<std::size_t>(4096, data.size() - pos)));
        while (auto frame = framer.next()) {
            if (const auto* a = std::get_if<AsyncAnswer>(&*frame); a != nullptr && a->parsed) {
                ++parsed_async;
            }
        }
    }
    const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
    const double mbps = static_cast<double>(data.size()) / 1e6 / elapsed.count();
    RecordProperty("random_bytes_MBps", std::to_string(mbps));
    std::cout << "[ framer ] random bytes: " << mbps << " MB/s\n";
    EXPECT_EQ(framer.stats().burst_frames, 0U);
    EXPECT_EQ(parsed_async, 0U);
    EXPECT_EQ(framer.stats().texts + framer.stats().replies, 0U);
}

// --- Synchronous replies --------------------------------------------------------------------

TEST(FramerTest, ReturnsReplyOfAnnouncedLength) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(2, {'n'}));
    EXPECT_TRUE(framer.reply_pending());
    feed(framer, "n");
    EXPECT_FALSE(framer.next().has_value());
    feed(framer, std::string_view("\x05", 1));
    auto frame = framer.next();
    ASSERT_TRUE(frame.has_value());
    const auto& reply = std::get<Reply>(*frame);
    ASSERT_EQ(reply.size, 2);
    EXPECT_EQ(reply.bytes[0], 'n');
    EXPECT_EQ(reply.bytes[1], 0x05);
    EXPECT_FALSE(framer.reply_pending());
    EXPECT_EQ(framer.stats().replies, 1U);
}

TEST(FramerTest, ParsesBurstFramesInterleavedWithExpectedReply) {
    const std::string burst = "[414AA08001FF150101FF150101FF150102FF130100]";
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(1, {'c'}));
    feed(framer, burst.substr(0, 20));
    EXPECT_FALSE(framer.next().has_value());
    feed(framer, burst.substr(20) + "{g0000}" + burst + "c" + burst);
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 5U);
    EXPECT_EQ(frames[0][0], 'B');
    EXPECT_EQ(frames[1][0], 'A');
    EXPECT_EQ(frames[2][0], 'B');
    EXPECT_EQ(frames[3], "R 63");
    EXPECT_EQ(frames[4][0], 'B');
    EXPECT_FALSE(framer.reply_pending());
    EXPECT_EQ(framer.stats().bytes_discarded, 0U);
}

TEST(FramerTest, DiscardsBytesThatCannotStartTheReply) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(2, {'x'}));
    feed(framer, std::string_view("\x00q]x\x01\x02", 6));
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0], "R 7801");
    // 0x00 q ] before the reply; 0x02 after it is garbage because no reply is expected any more.
    EXPECT_EQ(framer.stats().bytes_discarded, 4U);
    EXPECT_EQ(framer.stats().resyncs, 2U);
    EXPECT_EQ(framer.buffered(), 0U);
}

TEST(FramerTest, ReplyWithoutFirstByteRuleTakesAnyByte) {
    ReplySpec spec;
    spec.length = 3;
    Framer framer;
    framer.expect_reply(spec);
    feed(framer, "[12]");
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0], "R 5B3132");
}

TEST(FramerTest, DataReplyBelowDelimitersSkipsFramesFirst) {
    Framer framer;
    framer.expect_reply(ReplySpec::data(2, 0x0F));
    feed(framer, std::string("[7427C9000000150100]{g0000}\x0A\x5B", 29));
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 3U);
    EXPECT_EQ(frames[2], "R 0A5B");
}

TEST(FramerTest, TruncatedFrameBeforeReplyIsDroppedAndReplyKept) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(2, {'n'}));
    feed(framer, "[414AA080n\x03");
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0], "R 6E03");
    EXPECT_EQ(framer.stats().truncated_frames, 1U);
}

TEST(FramerTest, ReplyBytesWithoutExpectationAreGarbage) {
    Framer framer;
    feed(framer, "n\x05");
    EXPECT_TRUE(drain(framer).empty());
    EXPECT_EQ(framer.stats().bytes_discarded, 2U);
}

TEST(FramerTest, ExpectReplyReplacesPreviousExpectation) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(2, {'n'}));
    framer.expect_reply(ReplySpec::with_lead(1, {'c'}));
    feed(framer, "nc");
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0], "R 63");
}

TEST(FramerTest, CancelReplyTurnsLaterBytesIntoGarbage) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(3, {'h'}));
    feed(framer, "h\x01");
    EXPECT_FALSE(framer.next().has_value());
    framer.cancel_reply();
    EXPECT_FALSE(framer.reply_pending());
    feed(framer, "\x02[7427C9000000150100]");
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0][0], 'B');
    EXPECT_EQ(framer.stats().bytes_discarded, 3U);
}

TEST(FramerTest, ZeroLengthReplyCompletesWithoutInput) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(0, {'G'}));
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0], "R ");
    EXPECT_FALSE(framer.reply_pending());
}

TEST(FramerTest, ZeroLengthTextCompletesWithoutInput) {
    Framer framer;
    framer.expect_reply(ReplySpec::free_text(0));
    EXPECT_EQ(drain(framer), std::vector<std::string>{"T ''"});
    EXPECT_FALSE(framer.reply_pending());
    EXPECT_EQ(framer.stats().texts, 1U);
}

TEST(FramerTest, ClampsReplyLengthToLongestReply) {
    Framer framer;
    framer.expect_reply(ReplySpec::with_lead(40, {'v'}));
    feed(framer, "v" + std::string(30, '\x01'));
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(std::get<Reply>(frames[0]).size, kMaxReplyBytes);
}

// --- Text replies ---------------------------------------------------------------------------

TEST(FramerTest, CollectsTextReplyUpToLineFeed) {
    Framer framer;
    framer.expect_reply(ReplySpec::free_text(200));
    feed(framer, "[7427C9000000150100]ZSTAR3 v1.0\tbuilt [2009]\r\n[7427C9000000150100]");
    auto frames = drain_frames(framer);
    ASSERT_EQ(frames.size(), 3U);
    EXPECT_TRUE(std::holds_alternative<BurstFrame>(frames[0]));
    EXPECT_EQ(std::get<TextReply>(frames[1]).text, "ZSTAR3 v1.0\tbuilt [2009]\r\n");
    EXPECT_TRUE(std::holds_alternative<BurstFrame>(frames[2]));
    EXPECT_FALSE(framer.reply_pending());
    EXPECT_EQ(framer.stats().texts, 1U);
}

TEST(FramerTest, EndsTextAtMaximumLength) {
    Framer framer;
    framer.expect_reply(ReplySpec::free_text(5));
    feed(framer, "abcdefg");
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0], "T 'abcde'");
    EXPECT_EQ(framer.stats().bytes_discarded, 2U);  // "fg": no text expected any more
}

TEST(FramerTest, EndsTextAtNonTextByte) {
    Framer framer;
    framer.expect_reply(ReplySpec::free_text(64));
    feed(framer, std::string("\x01\x02info\x00[7427C9000000150100]", 27));
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 2U);
    EXPECT_EQ(frames[0], "T 'info'");
    EXPECT_EQ(frames[1][0], 'B');
    EXPECT_EQ(framer.stats().bytes_discarded, 3U);
}

TEST(FramerTest, CancelReplyReturnsPartialText) {
    Framer framer;
    framer.expect_reply(ReplySpec::free_text(64));
    feed(framer, "ZSTAR3 v1");
    EXPECT_FALSE(framer.next().has_value());
    framer.cancel_reply();
    const auto frames = drain(framer);
    ASSERT_EQ(frames.size(), 1U);
    EXPECT_EQ(frames[0], "T 'ZSTAR3 v1'");
    EXPECT_EQ(framer.buffered(), 0U);
    EXPECT_EQ(framer.stats().bytes_discarded, 0U);
}

TEST(FramerTest, CancelReplyWithoutTextReturnsNothing) {
    Framer framer;
    framer.expect_reply(ReplySpec::free_text(64));
    framer.cancel_reply();
    EXPECT_FALSE(framer.next().has_value());
}

}  // namespace
}  // namespace zstar::driver::framer_test

namespace zstar::driver::framer_test {
namespace {

TEST(FramerByteOrderTest, SixteenBitSamplesCanBeReadLeastSignificantByteFirst) {
    // One 16-bit 30 Hz frame: x = 0x0140, y = 0xFF00, z = 0x3F00 as written on the wire.
    const std::string frame = "[100000200140FF003F000100]";
    for (const bool msb_first : {true, false}) {
        FramerConfig config;
        config.sample_msb_first = msb_first;
        Framer framer(config);
        framer.feed(std::span<const std::uint8_t>(
            reinterpret_cast<const std::uint8_t*>(frame.data()), frame.size()));
        const auto out = framer.next();
        ASSERT_TRUE(out.has_value());
        const auto& burst = std::get<BurstFrame>(*out);
        ASSERT_TRUE(burst.mode16);
        if (msb_first) {
            EXPECT_EQ(burst.samples[0].counts[0], 0x0140);
            EXPECT_EQ(burst.samples[0].counts[2], 0x3F00);
        } else {
            EXPECT_EQ(burst.samples[0].counts[0], 0x4001);
            EXPECT_EQ(burst.samples[0].counts[1], 0x00FF);
            EXPECT_EQ(burst.samples[0].counts[2], 0x003F);
        }
    }
}

}  // namespace
}  // namespace zstar::driver::framer_test
