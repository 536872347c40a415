// The human lines of zstarctl watch, and tolerant decoding of the daemon's lines.
#include "format.hpp"

#include <string_view>
#include <variant>

#include <gtest/gtest.h>

#include "zstar/proto/codec.hpp"

namespace zstar::ctl {
namespace {

/// The message of type T that `line` decodes to (a failure, and T{}, when it is anything else).
template <typename T>
T decoded(std::string_view line) {
    const proto::Decoded d = proto::decode(line);
    const auto* message = std::get_if<proto::Message>(&d);
    const T* m = message != nullptr ? std::get_if<T>(message) : nullptr;
    EXPECT_NE(m, nullptr) << line;
    return m != nullptr ? *m : T{};
}

TEST(FormatTest, NumbersAreSignedAndNeverNegativeZero) {
    EXPECT_EQ(fixed(2.985, 2), "2.98");  // binary 2.98499..., to_chars rounds exactly
    EXPECT_EQ(fixed(-0.001, 2), "0.00");
    EXPECT_EQ(signed_fixed(-0.001, 2), "+0.00");
    EXPECT_EQ(signed_fixed(1.234, 2), "+1.23");
    EXPECT_EQ(signed_fixed(-0.4, 2), "-0.40");
}

TEST(FormatTest, StrokeLineLikeTheProtocolExample) {
    const auto s = decoded<proto::Stroke>(
        R"({"class":"STROKE","sensor":0,"stroke":4,"t_start":14.91,"t_end":15.72,"press":15.02,)"
        R"("release":15.60,"displacement":[0.0021,0.0297,-0.0004],"distance":0.02977,)"
        R"("confidence":0.93,"reasons":[],"path":[[14.91,0,0,0],[14.9183,0,0,0.00001]]})");
    EXPECT_EQ(format_stroke(s),
              "stroke 4: 2.98 cm  (dx +0.21 dy +2.97 cm)  0.58 s  confidence 0.93");
    ASSERT_TRUE(s.path);
    EXPECT_EQ(s.path->size(), 2U);
}

TEST(FormatTest, StrokeLineListsReasonsAndOtherSensors) {
    proto::Stroke s;
    s.sensor = 2;
    s.stroke = 11;
    s.press = 1.0;
    s.release = 1.5;
    s.displacement = {-0.01, 0.0, 0.0};
    s.distance = 0.01;
    s.confidence = 0.61;
    s.reasons = {"low_signal", "lost_frames"};
    EXPECT_EQ(format_stroke(s),
              "sensor 2 stroke 11: 1.00 cm  (dx -1.00 dy +0.00 cm)  0.50 s  confidence 0.61 "
              "(low_signal, lost_frames)");
}

TEST(FormatTest, StrokeLineShowsTheUncertaintyInCm) {
    // 1.5: "3.02 cm +- 0.14" (the 1-sigma error of the distance); a 1.4 daemon's STROKE keeps
    // the old line (the tests above).
    const auto s = decoded<proto::Stroke>(
        R"({"class":"STROKE","sensor":0,"stroke":4,"press":15.02,"release":15.60,)"
        R"("displacement":[0.0021,0.0301,-0.0004],"distance":0.03017,"confidence":0.9,)"
        R"("uncertainty":0.00137,"reasons":[]})");
    EXPECT_EQ(format_stroke(s),
              "stroke 4: 3.02 cm +- 0.14  (dx +0.21 dy +3.01 cm)  0.58 s  confidence 0.90");
}

TEST(FormatTest, CursorShowsProvisionalPositionInCm) {
    const auto p = decoded<proto::Position>(
        R"({"class":"POSITION","sensor":0,"stroke":4,"t":15.2,"position":[0.0123,-0.0040,-0.0003],"provisional":true})");
    EXPECT_EQ(format_cursor(p), "stroke 4  \u25CF  x +1.23 cm  y -0.40 cm");
}

TEST(FormatTest, CursorThrottleKeepsAbout20HzAndDrawsNewStrokes) {
    CursorThrottle throttle(20.0);
    int drawn = 0;
    for (int i = 0; i < 120; ++i) {  // one second of POSITION at 120 Hz
        drawn += throttle.due(0, 1, i / 120.0) ? 1 : 0;
    }
    EXPECT_GE(drawn, 19);
    EXPECT_LE(drawn, 24);
    EXPECT_TRUE(throttle.due(0, 2, 1.0));  // a new stroke draws at once
}

TEST(FormatTest, DeviceEvents) {
    const auto d = decoded<proto::Device>(
        R"({"class":"DEVICE","path":"/dev/ttyACM0","activated":true,"state":"streaming","vendor_id":"15a2","sensors":[0]})");
    EXPECT_EQ(d.vendor_id, std::optional<std::uint16_t>(0x15a2));
    EXPECT_EQ(format_device_event(d), "receiver /dev/ttyACM0 connected, sensors 0");
    const auto down = decoded<proto::Device>(
        R"({"class":"DEVICE","path":"/dev/ttyACM0","activated":false,"state":"absent"})");
    EXPECT_EQ(format_device_event(down), "receiver /dev/ttyACM0 lost (absent)");
}

TEST(FormatTest, DecodingIgnoresUnknownFieldsAndBadTypes) {
    EXPECT_TRUE(std::holds_alternative<proto::NotAnObject>(proto::decode("not json")));
    EXPECT_TRUE(std::holds_alternative<proto::NotAnObject>(proto::decode("[1,2]")));
    const auto s = decoded<proto::Sample>(
        R"({"class":"SAMPLE","sensor":"zero","t":1.5,"acc":[1,"x",9.80665],"buttons":1,"new":[1]})");
    EXPECT_EQ(s.sensor, 0U);
    EXPECT_DOUBLE_EQ(s.t, 1.5);
    EXPECT_DOUBLE_EQ(s.acc[1], 0.0);
    EXPECT_EQ(format_sample(s), "s0  1.500 s  acc  +0.102  +0.000  +1.000 g  buttons 1");
}

TEST(FormatTest, StatusTableKeepsTheDaemonsOrder) {
    const std::string table = format_status(
        R"({"class":"STATUS","frames":1200,"samples":4800,"lost_frames":3,"per_client":)"
        R"([{"id":1,"sent":99,"dropped":0}]})");
    EXPECT_LT(table.find("frames"), table.find("samples"));
    EXPECT_LT(table.find("samples"), table.find("lost frames"));
    EXPECT_NE(table.find("4800"), std::string::npos);
    EXPECT_NE(table.find("per client"), std::string::npos);
    EXPECT_NE(table.find("dropped"), std::string::npos);
    EXPECT_NE(table.find("99"), std::string::npos);
}

TEST(FormatTest, StatusTableShowsFieldsThisClientDoesNotKnow) {
    const std::string table = format_status(
        R"({"class":"STATUS","frames":1,"future_counter":77,"recording":{"active":true}})");
    EXPECT_NE(table.find("future counter"), std::string::npos) << table;
    EXPECT_NE(table.find("77"), std::string::npos) << table;
    EXPECT_NE(table.find(R"({"active":true})"), std::string::npos) << table;
}

TEST(FormatTest, SelfCalibrationLinesPerSensor) {
    // STATUS 1.6: bias in m/s^2, spread in radians, residuals in m/s^2.
    const std::string line =
        R"({"class":"STATUS","frames":1,"self_calibration":{"mode":"apply","file":"/var/lib/zstard/s0.cal.self",)"
        R"("sensors":[{"sensor":0,"state":"ready","applied":true,"rests":21,"rests_needed":12,"rejected":0,)"
        R"("spread":0.837758,"spread_needed":0.523599,"confidence":0.97,"residual_before":0.41188,)"
        R"("residual_after":0.0098067,"residual_heldout":0.012749,"bias":[0.1176798,-0.0784532,0.3040062],)"
        R"("scale":[0.012,-0.008,0.003],"cross":0.004},)"
        R"({"sensor":1,"state":"collecting","rests":5,"rests_needed":12,"spread":0.0523599,"spread_needed":0.523599},)"
        R"({"sensor":2,"state":"refused","rests":14,"rests_needed":12,"spread":0.6,"spread_needed":0.523599}]}})";
    const std::string table = format_status(line);
    EXPECT_NE(
        table.find("self-calibration: apply, kept in /var/lib/zstard/s0.cal.self\n"
                   "  sensor 0: applied (21 rests, spread 48 deg, bias +12/-8/+31 mg, scale "
                   "+1.2/-0.8/+0.3 %, cross 0.4 %; |a| error 42.0 -> 1.0 mg, held out 1.3 mg, "
                   "confidence 0.97)\n"
                   "  sensor 1: collecting (5 of 12 rests, spread 3 of 30 deg)\n"
                   "  sensor 2: refused (no held-out gain) (14 rests, spread 34 deg"),
        std::string::npos)
        << table;
    EXPECT_EQ(table.find("{\"mode\""), std::string::npos) << table;  // not dumped as JSON
    proto::SelfCalibration off_file;
    off_file.mode = "report";
    off_file.file_error = "cannot create /x.tmp: Permission denied";
    EXPECT_EQ(format_self_calibration(off_file),
              "self-calibration: report, not kept across restarts\n"
              "  file problem: cannot create /x.tmp: Permission denied\n"
              "  (no sensor seen yet)\n");
}

TEST(FormatTest, DevicesTableOneBlockPerReceiver) {
    const auto devices = decoded<proto::Devices>(
        R"({"class":"DEVICES","devices":[{"class":"DEVICE","path":"/dev/ttyACM0","activated":true,)"
        R"("state":"streaming","vendor_id":"15a2","product_id":"0038","serial":"0001",)"
        R"("usb_port":"1-2.3","sensors":[0,1],"mode16":false},7,{"path":"/dev/ttyACM1"}]})");
    EXPECT_EQ(format_devices(devices),
              "/dev/ttyACM0  active  state streaming\n"
              "   usb 15a2:0038  serial 0001  port 1-2.3\n"
              "   sensors 0, 1  mode16 no\n"
              "/dev/ttyACM1  inactive\n"
              "   sensors none  mode16 no\n");
    EXPECT_EQ(format_devices(proto::Devices{}),
              "no receiver known to zstard (it waits for one to be plugged in)\n");
}

}  // namespace
}  // namespace zstar::ctl
