// JSON-lines encoding: one line per message, exact golden lines, floats that round-trip.
#include "zstar/proto/codec.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace zstar::proto {
namespace {

TEST(CodecTest, EncodesOneLinePerMessageWithItsClass) {
    EXPECT_EQ(
        encode(Version{"0.1.0", 1, 0}),
        "{\"class\":\"VERSION\",\"release\":\"0.1.0\",\"proto_major\":1,\"proto_minor\":0}\n");
    EXPECT_EQ(encode(StrokeStart{0, 3, 1.5}),
              "{\"class\":\"STROKE_START\",\"sensor\":0,\"stroke\":3,\"t\":1.5}\n");
    EXPECT_EQ(encode(Gap{2, 100, 8}),
              "{\"class\":\"GAP\",\"sensor\":2,\"first_seq\":100,\"samples\":8}\n");
    EXPECT_EQ(encode(Error{"bad \"request\"\n"}),
              "{\"class\":\"ERROR\",\"message\":\"bad \\\"request\\\"\\n\"}\n");
}

TEST(CodecTest, StrokeCarriesTheFieldsZstarReplayPrints) {
    Stroke s;
    s.sensor = 1;
    s.stroke = 2;
    s.t_start = 1.25;
    s.t_end = 1.875;
    s.displacement = {0.01, -0.02, 0.001};
    s.distance = 0.0223606797749979;
    s.confidence = 0.93;
    s.reasons = {"low_signal"};
    s.path = std::vector<PathPoint>{{1.25, {0, 0, 0}}, {1.875, {0.01, -0.02, 0.001}}};
    const std::string line = encode(s);
    ASSERT_EQ(line.back(), '\n');
    EXPECT_EQ(line.find('\n'), line.size() - 1);
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["class"], "STROKE");
    EXPECT_EQ(j["sensor"], 1);
    EXPECT_EQ(j["displacement"][1], -0.02);
    EXPECT_EQ(j["distance"].get<double>(), 0.0223606797749979);
    EXPECT_EQ(j["path"].size(), 2U);
    EXPECT_EQ(j["path"][1][0], 1.875);
    EXPECT_EQ(j["reasons"][0], "low_signal");
    EXPECT_FALSE(j.contains("time"));
    s.path.reset();
    EXPECT_FALSE(nlohmann::json::parse(encode(s)).contains("path"));
}

TEST(CodecTest, FloatsRoundTripExactly) {
    const double values[] = {0.1, 1.0 / 3.0, 6.02214076e23, -1e-300, 0.0291};
    for (double v : values) {
        Sample s;
        s.t = v;
        s.acc = {v, -v, v * 2};
        const auto j = nlohmann::json::parse(encode(s));
        EXPECT_EQ(j["t"].get<double>(), v);
        EXPECT_EQ(j["acc"][1].get<double>(), -v);
    }
}

TEST(CodecTest, InvalidUtf8IsReplacedNotThrown) {
    EXPECT_NO_THROW(static_cast<void>(encode(Error{std::string("\xff\xfe bad")})));
}

TEST(CodecTest, ClassNames) {
    EXPECT_STREQ(class_name(Message{Position{}}), "POSITION");
    EXPECT_STREQ(class_name(Message{Stroke{}}), "STROKE");
    EXPECT_TRUE(nlohmann::json::parse(encode(Position{})).at("provisional").get<bool>());
}

}  // namespace
}  // namespace zstar::proto
