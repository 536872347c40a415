// JSON-lines encoding: one line per message, exact golden lines, floats that round-trip.
#include "zstar/proto/codec.hpp"

#include <limits>
#include <string>
#include <vector>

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
    EXPECT_FALSE(j.contains("uncertainty"));  // only when known (1.5)
    s.uncertainty = 0.0014;
    EXPECT_EQ(nlohmann::json::parse(encode(s))["uncertainty"].get<double>(), 0.0014);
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

TEST(CodecTest, WatchEchoesThePolicy) {
    Watch w;
    w.enable = true;
    w.sensor = 3;
    w.rate = 10;
    w.path = false;
    EXPECT_EQ(encode(w),
              "{\"class\":\"WATCH\",\"enable\":true,\"samples\":false,\"positions\":true,"
              "\"strokes\":true,\"sensor\":3,\"rate\":10.0,\"path\":false}\n");
}

TEST(CodecTest, DevicesNestDeviceObjects) {
    Device d;
    d.path = "/dev/ttyACM0";
    d.activated = true;
    d.state = "streaming";
    d.vendor_id = 0x15a2;
    d.product_id = 0x0038;
    d.serial = "ABC";
    d.sensors = {0, 2};
    const auto single = nlohmann::json::parse(encode(d));
    EXPECT_EQ(encode(d).rfind("{\"class\":\"DEVICE\",", 0), 0U);
    EXPECT_EQ(single["class"], "DEVICE");
    EXPECT_EQ(single["vendor_id"], "15a2");
    EXPECT_EQ(single["product_id"], "0038");
    EXPECT_EQ(single["sensors"], nlohmann::json::array({0, 2}));
    EXPECT_FALSE(single.contains("usb_port"));
    EXPECT_EQ(single["mode16"], false);

    const std::string line = encode(Devices{{d, Device{}}});
    EXPECT_EQ(line.find('\n'), line.size() - 1);
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["class"], "DEVICES");
    ASSERT_EQ(j["devices"].size(), 2U);
    EXPECT_EQ(j["devices"][0], single);
    EXPECT_EQ(j["devices"][1]["class"], "DEVICE");
    EXPECT_FALSE(j["devices"][1].contains("vendor_id"));
    EXPECT_EQ(nlohmann::json::parse(encode(Devices{}))["devices"], nlohmann::json::array());
}

TEST(CodecTest, StatusCarriesCountersAndPerClient) {
    Status s;
    s.frames = 100;
    s.lost_frames = 2;
    s.parse_errors = 3;
    s.clients = 2;
    s.clients_dropped = 1;
    s.per_client = {{1, 50, 4, 7, 120}, {2, 9, 0, 0, 0}};
    const auto j = nlohmann::json::parse(encode(s));
    EXPECT_EQ(encode(s).rfind("{\"class\":\"STATUS\",", 0), 0U);
    EXPECT_EQ(j["frames"], 100);
    EXPECT_EQ(j["lost_frames"], 2);
    EXPECT_EQ(j["parse_errors"], 3);
    EXPECT_EQ(j["clients"], 2);
    EXPECT_EQ(j["clients_dropped"], 1);
    ASSERT_EQ(j["per_client"].size(), 2U);
    EXPECT_EQ(j["per_client"][0]["id"], 1);
    EXPECT_EQ(j["per_client"][0]["sent"], 50);
    EXPECT_EQ(j["per_client"][0]["dropped"], 4);
    EXPECT_EQ(j["per_client"][0]["skipped"], 7);
    EXPECT_EQ(j["per_client"][0]["queued_bytes"], 120);
    EXPECT_EQ(nlohmann::json::parse(encode(Status{}))["per_client"], nlohmann::json::array());
}

TEST(CodecTest, StatusCarriesTheClientSummary) {  // 1.2
    Status s;
    s.queued_bytes = 70000;
    s.requests_limited = 12;
    const auto j = nlohmann::json::parse(encode(s));
    EXPECT_EQ(j["queued_bytes"], 70000);
    EXPECT_EQ(j["requests_limited"], 12);
}

TEST(CodecTest, PollHoldsSampleAndPositionObjects) {
    Poll p;
    p.time = 1700000000.25;
    p.samples.push_back(Sample{1, 2.5, {0.1, 0.2, 9.8}, 1, false});
    p.positions.push_back(Position{1, 4, 2.5, {0.01, 0.02, 0.0}, true});
    const auto j = nlohmann::json::parse(encode(p));
    EXPECT_EQ(j["class"], "POLL");
    EXPECT_EQ(j["time"].get<double>(), 1700000000.25);
    EXPECT_EQ(j["samples"][0], nlohmann::json::parse(encode(p.samples[0])));
    EXPECT_EQ(j["positions"][0], nlohmann::json::parse(encode(p.positions[0])));
    EXPECT_EQ(j["samples"][0]["class"], "SAMPLE");
    EXPECT_STREQ(class_name(Message{p}), "POLL");
    EXPECT_STREQ(class_name(Message{Watch{}}), "WATCH");
    EXPECT_STREQ(class_name(Message{Devices{}}), "DEVICES");
}

TEST(CodecTest, DirectEncoderWritesTheBytesOfTheJsonTree) {
    // encode() writes SAMPLE, STROKE_START, POSITION, STROKE and GAP without a json tree; every
    // byte must be what encode_json() (nlohmann's dump) gives, for awkward numbers and strings.
    const double values[] = {0.0,
                             -0.0,
                             1.0,
                             -1.0,
                             0.1,
                             1.0 / 3.0,
                             0.6000000000000001,
                             1e-7,
                             -2.5e-300,
                             4.9e-324,
                             1e15,
                             1e16,
                             1e21,
                             123456789.125,
                             1.7976931348623157e308,
                             std::numeric_limits<double>::quiet_NaN(),
                             std::numeric_limits<double>::infinity(),
                             -std::numeric_limits<double>::infinity()};
    const std::string strings[] = {"",
                                   "low_signal",
                                   "2026-12-15T19:41:58.123Z",
                                   "quote \" in",
                                   "back\\slash",
                                   "tab\there",
                                   "del \x7f",
                                   "caf\xc3\xa9",
                                   "bad \xff utf-8"};
    std::vector<Message> messages;
    for (const double v : values) {
        messages.emplace_back(Sample{3, v, {v, -v, 2 * v}, 5, false});
        messages.emplace_back(Sample{15, v, {1, 2, 3}, 0, true});
        messages.emplace_back(StrokeStart{1, 4294967295U, v});
        messages.emplace_back(Position{2, 7, v, {v, 0.5, -v}, true});
        messages.emplace_back(Position{2, 7, v, {v, 0.5, -v}, false});
        Stroke s;
        s.sensor = 9;
        s.stroke = 12;
        s.t_start = v;
        s.t_end = 1.5;
        s.press = -v;
        s.release = 2.25;
        s.displacement = {v, 0.01, -0.02};
        s.distance = v;
        s.confidence = 0.93;
        messages.emplace_back(s);
        s.uncertainty = v;
        s.reasons = {"low_signal", "lost_frames"};
        messages.emplace_back(s);
        s.covariance = std::array<double, 3>{v * v, -v / 3, 2.5e-6};
        messages.emplace_back(s);
        s.path = std::vector<PathPoint>{};
        messages.emplace_back(s);
        s.path = std::vector<PathPoint>{{v, {0, v, 1}}, {1.875, {0.01, -0.02, v}}};
        s.time = "2026-12-15T19:41:58Z";
        messages.emplace_back(s);
    }
    for (const std::string& text : strings) {
        Stroke s;
        s.reasons = {text};
        messages.emplace_back(s);
        s.reasons = {"low_signal", text};
        s.time = text;
        messages.emplace_back(s);
    }
    messages.emplace_back(Gap{0, 0, 0, true});
    messages.emplace_back(Gap{15, 18446744073709551615ULL, 241, false});
    messages.emplace_back(Version{"0.1.0", 1, 5});
    for (const Message& m : messages) {
        EXPECT_EQ(encode(m), encode_json(m)) << encode_json(m);
    }
}

}  // namespace
}  // namespace zstar::proto
