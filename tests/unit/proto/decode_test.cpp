// decode(): round trips through encode() for every message class, the protocol's own examples,
// and the tolerance PROTOCOL.md promises clients (unknown fields and classes, wrong types,
// missing fields, garbage).
#include <cstddef>
#include <cstdint>
#include <limits>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/proto/codec.hpp"

namespace zstar::proto {
namespace {

using json = nlohmann::json;

/// Readable in a failure message: a message as its encoded line.
std::string describe(const Decoded& d) {
    if (const auto* m = std::get_if<Message>(&d)) {
        return encode(*m);
    }
    if (const auto* u = std::get_if<UnknownClass>(&d)) {
        return "UnknownClass{\"" + u->name + "\"}";
    }
    return "NotAnObject";
}

void expect_decodes_to(std::string_view line, const Decoded& want) {
    const Decoded got = decode(line);
    EXPECT_TRUE(got == want) << "line: " << line << "\n got: " << describe(got)
                             << "\nwant: " << describe(want);
}

// --- messages with every field away from its default ------------------------------------------

Sample full_sample() {
    return Sample{3, 12.3416, {0.156, -0.311, 9.65}, 5, true};
}

Position full_position() {
    return Position{1, 7, 15.2, {0.0042, -0.0101, -0.0003}, false};
}

Device full_device() {
    Device d;
    d.path = "/dev/serial/by-id/usb-Freescale_ZSTAR3-if00";
    d.activated = true;
    d.state = "streaming";
    d.vendor_id = 0x15a2;
    d.product_id = 0x0038;
    d.serial = "0001";
    d.usb_port = "1-2.3";
    d.sensors = {0, 1, 15};
    d.mode16 = true;
    return d;
}

Stroke full_stroke() {
    Stroke s;
    s.sensor = 15;
    s.stroke = 4000000000U;
    s.t_start = 14.91;
    s.t_end = 15.72;
    s.press = 15.025;
    s.release = 15.6;
    s.displacement = {0.0021, 0.0298, -0.0004};
    s.distance = 0.02987;
    s.confidence = 0.93;
    s.uncertainty = 0.0014;
    s.reasons = {"low_signal", "lost_frames"};
    s.path = std::vector<PathPoint>{{14.91, {0, 0, 0}}, {14.9183, {1e-5, -2e-5, 1.0 / 3.0}}};
    s.time = "2024-06-10T08:00:00.250Z";
    return s;
}

TEST(ProtoDecodeTest, StrokeUncertaintyRoundTripsAndIsOptional) {
    // 1.5: `uncertainty` (m) round-trips exactly; a 1.4 daemon's STROKE has none and decodes
    // as before; a negative, non-finite or non-number value is no uncertainty.
    Stroke s = full_stroke();
    s.uncertainty = 1.0 / 700.0;
    expect_decodes_to(encode(s), Decoded{Message{s}});
    s.uncertainty.reset();
    const std::string old_line = encode(s);
    EXPECT_EQ(old_line.find("uncertainty"), std::string::npos);
    expect_decodes_to(old_line, Decoded{Message{s}});
    Stroke want;
    want.confidence = 1.0;
    for (const char* bad : {R"({"class":"STROKE","uncertainty":-0.01})",
                            R"({"class":"STROKE","uncertainty":"0.01"})",
                            R"({"class":"STROKE","uncertainty":null})",
                            R"({"class":"STROKE","uncertainty":[0.01]})"}) {
        SCOPED_TRACE(bad);
        expect_decodes_to(bad, Decoded{Message{want}});
    }
    want.uncertainty = 0.0;
    expect_decodes_to(R"({"class":"STROKE","uncertainty":0})", Decoded{Message{want}});
}

TEST(ProtoDecodeTest, StrokeCovarianceRoundTripsAndIsOptional) {
    // 1.7: `covariance` (m^2: xx, xy, yy) round-trips exactly; a 1.6 daemon's STROKE has none;
    // anything that is not a covariance (wrong length, a negative variance, |xy| above the
    // geometric mean of the variances, a non-number) is unknown.
    Stroke s = full_stroke();
    s.covariance = std::array<double, 3>{2.1e-6, -3.0e-7, 1.0 / 7e5};
    expect_decodes_to(encode(s), Decoded{Message{s}});
    s.covariance.reset();
    const std::string old_line = encode(s);
    EXPECT_EQ(old_line.find("covariance"), std::string::npos);
    expect_decodes_to(old_line, Decoded{Message{s}});
    Stroke want;
    want.confidence = 1.0;
    for (const char* bad : {R"({"class":"STROKE","covariance":[1e-6,0]})",
                            R"({"class":"STROKE","covariance":[1e-6,0,1e-6,0]})",
                            R"({"class":"STROKE","covariance":[-1e-6,0,1e-6]})",
                            R"({"class":"STROKE","covariance":[1e-6,2e-6,1e-6]})",
                            R"({"class":"STROKE","covariance":[1e-6,"0",1e-6]})",
                            R"({"class":"STROKE","covariance":null})",
                            R"({"class":"STROKE","covariance":1e-6})"}) {
        SCOPED_TRACE(bad);
        expect_decodes_to(bad, Decoded{Message{want}});
    }
    want.covariance = std::array<double, 3>{0.0, 0.0, 0.0};
    expect_decodes_to(R"({"class":"STROKE","covariance":[0,0,0]})", Decoded{Message{want}});
}

Status full_status() {
    Status s;
    s.frames = 120345;
    s.samples = 120340;
    s.lost_frames = 12;
    s.lost_samples = 48;
    s.parse_errors = 1;
    s.bytes_discarded = 17;
    s.reconnects = 2;
    s.strokes = 31;
    s.clients = 2;
    s.clients_dropped = 1;
    s.per_client = {{3, 5120, 1, 4608, 77}, {7, 12, 0, 0, 0}};
    s.queued_bytes = 4096;
    s.requests_limited = 9;
    s.igtl_clients = 4;
    s.recording = Recording{false, "/var/lib/zstard/session-1.cap", 123456789, "disk full"};
    SensorSelfCalibration sensor;
    sensor.sensor = 2;
    sensor.state = "ready";
    sensor.applied = true;
    sensor.rests = 21;
    sensor.rests_needed = 12;
    sensor.rejected = 1;
    sensor.spread = 0.8377580409572781;
    sensor.spread_needed = 0.5235987755982988;
    sensor.confidence = 0.97;
    sensor.residual_before = 0.41;
    sensor.residual_after = 0.0098;
    sensor.residual_heldout = 0.0125;
    sensor.bias = {0.1177, -0.0785, 0.304};
    sensor.scale = {0.012, -0.008, 1.0 / 3.0};
    sensor.cross = 0.004;
    s.self_calibration = SelfCalibration{
        "apply", "/var/lib/zstard/sensor0.cal.self", "", {sensor, SensorSelfCalibration{}}};
    return s;
}

Poll full_poll() {
    Sample second = full_sample();
    second.sensor = 0;
    second.interpolated = false;
    return Poll{1718000000.25, {full_sample(), second}, {full_position()}};
}

/// One message of every class, every member set and none at its default.
std::vector<Message> full_messages() {
    return {Version{"1.2.3-rc1", 2, 7},
            full_sample(),
            StrokeStart{2, 4000000000U, 15.025},
            full_position(),
            full_stroke(),
            Gap{4, 1532, std::numeric_limits<std::uint64_t>::max(), false},
            Error{"unknown request ?FOO \"quoted\"\n caf\u00e9"},
            Watch{true, true, false, false, 3, 12.5, false},
            full_device(),
            Devices{{full_device(), Device{}}},
            full_status(),
            full_poll(),
            Strokes{5, 32}};
}

template <std::size_t... I>
std::vector<Message> default_messages(std::index_sequence<I...>) {
    return {Message{std::in_place_index<I>}...};
}

/// A default-constructed message of every class, in variant order.
std::vector<Message> default_messages() {
    return default_messages(std::make_index_sequence<std::variant_size_v<Message>>{});
}

TEST(ProtoDecodeTest, FullMessagesCoverEveryClass) {
    std::set<std::size_t> classes;
    for (const Message& m : full_messages()) {
        classes.insert(m.index());
        EXPECT_FALSE(m == default_messages()[m.index()]) << class_name(m);
    }
    EXPECT_EQ(classes.size(), std::variant_size_v<Message>);
}

TEST(ProtoDecodeTest, EveryMessageRoundTripsThroughEncode) {
    for (const Message& m : full_messages()) {
        expect_decodes_to(encode(m), Decoded{m});
    }
}

TEST(ProtoDecodeTest, DefaultsAndUnsetOptionalsRoundTrip) {
    for (const Message& m : default_messages()) {
        expect_decodes_to(encode(m), Decoded{m});
    }
    Stroke no_path = full_stroke();
    no_path.path.reset();
    no_path.time.reset();
    expect_decodes_to(encode(no_path), Decoded{Message{no_path}});
    Stroke empty_path = full_stroke();
    empty_path.path = std::vector<PathPoint>{};  // present but empty stays present
    expect_decodes_to(encode(empty_path), Decoded{Message{empty_path}});
    Status recording = full_status();
    recording.recording = Recording{true, "/tmp/a.cap", 10, ""};
    recording.igtl_clients = 0;
    expect_decodes_to(encode(recording), Decoded{Message{recording}});
    Device partial = full_device();
    partial.vendor_id = 0;
    partial.product_id = 0xffff;
    partial.serial.reset();
    expect_decodes_to(encode(partial), Decoded{Message{partial}});
}

TEST(ProtoDecodeTest, ExtremeValuesRoundTrip) {
    Sample s;
    s.sensor = std::numeric_limits<unsigned>::max();
    s.t = std::numeric_limits<double>::max();
    s.acc = {std::numeric_limits<double>::denorm_min(), -0.0, -1e-300};
    s.buttons = std::numeric_limits<unsigned>::max();
    expect_decodes_to(encode(s), Decoded{Message{s}});
    Watch w;
    w.sensor = std::numeric_limits<int>::min();
    expect_decodes_to(encode(w), Decoded{Message{w}});
    w.sensor = std::numeric_limits<int>::max();
    expect_decodes_to(encode(w), Decoded{Message{w}});
    Version v{"", std::numeric_limits<int>::min(), std::numeric_limits<int>::max()};
    expect_decodes_to(encode(v), Decoded{Message{v}});
}

TEST(ProtoDecodeTest, ProtocolDocumentExamples) {
    // The examples of PROTOCOL.md, written by hand: the field names are the spec's, not the
    // encoder's (a round trip alone would accept a name misspelt on both sides).
    expect_decodes_to(R"({"class":"VERSION","release":"0.1.0","proto_major":1,"proto_minor":1})",
                      Message{Version{"0.1.0", 1, 1}});
    expect_decodes_to(
        R"({"class":"SAMPLE","sensor":0,"t":12.3416,"acc":[0.156,0.311,9.65],"buttons":1})",
        Message{Sample{0, 12.3416, {0.156, 0.311, 9.65}, 1, false}});
    expect_decodes_to(R"({"class":"STROKE_START","sensor":0,"stroke":4,"t":15.025})",
                      Message{StrokeStart{0, 4, 15.025}});
    expect_decodes_to(
        R"({"class":"POSITION","sensor":0,"stroke":4,"t":15.2,"position":[0.0042,0.0101,-0.0003],"provisional":true})",
        Message{Position{0, 4, 15.2, {0.0042, 0.0101, -0.0003}, true}});

    Stroke s;
    s.stroke = 4;
    s.t_start = 14.91;
    s.t_end = 15.72;
    s.press = 15.025;
    s.release = 15.60;
    s.displacement = {0.0021, 0.0298, -0.0004};
    s.distance = 0.02987;
    s.confidence = 0.93;
    s.path = std::vector<PathPoint>{{14.91, {0, 0, 0}}, {14.9183, {0, 0, 0.00001}}};
    expect_decodes_to(
        R"({"class":"STROKE","sensor":0,"stroke":4,"t_start":14.91,"t_end":15.72,"press":15.025,"release":15.60,)"
        R"("displacement":[0.0021,0.0298,-0.0004],"distance":0.02987,"confidence":0.93,"reasons":[],)"
        R"("path":[[14.91,0,0,0],[14.9183,0,0,0.00001]]})",
        Message{s});

    expect_decodes_to(R"({"class":"GAP","sensor":0,"first_seq":1532,"samples":4})",
                      Message{Gap{0, 1532, 4, true}});
    expect_decodes_to(R"({"class":"ERROR","message":"unknown request ?FOO"})",
                      Message{Error{"unknown request ?FOO"}});
    expect_decodes_to(
        R"({"class":"WATCH","enable":true,"samples":false,"positions":true,"strokes":true,"sensor":-1,"rate":0.0,"path":true})",
        Message{Watch{true, false, true, true, -1, 0.0, true}});

    Device d;
    d.path = "/dev/ttyACM0";
    d.activated = true;
    d.state = "streaming";
    d.vendor_id = 0x15a2;
    d.product_id = 0x0038;
    d.serial = "0001";
    d.usb_port = "1-2.3";
    d.sensors = {0, 1};
    expect_decodes_to(
        R"({"class":"DEVICE","path":"/dev/ttyACM0","activated":true,"state":"streaming","vendor_id":"15a2","product_id":"0038","serial":"0001","usb_port":"1-2.3","sensors":[0,1],"mode16":false})",
        Message{d});

    Device listed;
    listed.path = "/dev/ttyACM0";
    listed.activated = true;
    listed.state = "streaming";
    listed.sensors = {0};
    expect_decodes_to(
        R"({"class":"DEVICES","devices":[{"class":"DEVICE","path":"/dev/ttyACM0","activated":true,"state":"streaming","sensors":[0],"mode16":false}]})",
        Message{Devices{{listed}}});

    Status st;
    st.frames = 120345;
    st.samples = 120340;
    st.lost_frames = 12;
    st.lost_samples = 48;
    st.parse_errors = 1;
    st.bytes_discarded = 17;
    st.strokes = 31;
    st.clients = 2;
    st.clients_dropped = 1;
    st.per_client = {{3, 5120, 0, 4608, 0}, {7, 12, 0, 0, 0}};
    expect_decodes_to(
        R"({"class":"STATUS","frames":120345,"samples":120340,"lost_frames":12,"lost_samples":48,"parse_errors":1,)"
        R"("bytes_discarded":17,"reconnects":0,"strokes":31,"clients":2,"clients_dropped":1,"per_client":)"
        R"([{"id":3,"sent":5120,"dropped":0,"skipped":4608,"queued_bytes":0},{"id":7,"sent":12,"dropped":0,"skipped":0,"queued_bytes":0}]})",
        Message{st});

    expect_decodes_to(
        R"({"class":"POLL","time":1718000000.25,"samples":[{"class":"SAMPLE","sensor":0,"t":12.3416,"acc":[0.156,0.311,9.65],"buttons":0}],"positions":[]})",
        Message{Poll{1718000000.25, {Sample{0, 12.3416, {0.156, 0.311, 9.65}, 0, false}}, {}}});
}

TEST(ProtoDecodeTest, StatusSelfCalibrationIsOptionalAndTolerant) {
    // 1.6: an older daemon's STATUS has none; one that cannot be used is absent.
    Status old;
    expect_decodes_to(R"({"class":"STATUS"})", Message{old});
    expect_decodes_to(R"({"class":"STATUS","self_calibration":"on"})", Message{old});
    Status st;
    st.self_calibration = SelfCalibration{};
    st.self_calibration->mode = "report";
    SensorSelfCalibration collecting;
    collecting.sensor = 1;
    collecting.state = "collecting";
    collecting.rests = 5;
    collecting.rests_needed = 12;
    collecting.spread = 0.05;
    collecting.bias = {0.1, 0, 0};
    st.self_calibration->sensors = {collecting};
    st.self_calibration->file_error = "cannot create /x.tmp: Permission denied";
    expect_decodes_to(
        R"({"class":"STATUS","self_calibration":{"mode":"report","file_error":"cannot create /x.tmp: Permission denied",)"
        R"("sensors":[{"sensor":1,"state":"collecting","rests":5,"rests_needed":12,"spread":0.05,"bias":[0.1,"x"],)"
        R"("colour":"red"},3]}})",
        Message{st});
    // The encoder writes every field, file_error only when there is one.
    const std::string line = encode(full_status());
    EXPECT_NE(
        line.find(
            R"("self_calibration":{"mode":"apply","file":"/var/lib/zstard/sensor0.cal.self","sensors":[{"sensor":2,"state":"ready","applied":true,"rests":21,"rests_needed":12,"rejected":1,)"),
        std::string::npos)
        << line;
    EXPECT_EQ(line.find("file_error"), std::string::npos);
}

TEST(ProtoDecodeTest, LineEndingsAndSurroundingWhitespaceDoNotMatter) {
    const Message gap = Gap{1, 2, 3, true};
    const std::string line = R"({"class":"GAP","sensor":1,"first_seq":2,"samples":3})";
    expect_decodes_to(line, gap);
    expect_decodes_to(line + "\n", gap);
    expect_decodes_to(line + "\r\n", gap);
    expect_decodes_to("  " + line + "\t", gap);
}

// --- tolerance ---------------------------------------------------------------------------------

/// The JSON object of `m`'s encoded line.
json object_of(const Message& m) {
    return json::parse(encode(m));
}

TEST(ProtoDecodeToleranceTest, UnknownFieldsAreIgnoredAtEveryLevel) {
    for (const Message& m : full_messages()) {
        json j = object_of(m);
        j["zz_future"] = {{"nested", {1, 2, 3}}, {"class", "STROKE"}};
        j["aaa"] = nullptr;
        expect_decodes_to(j.dump(), Decoded{m});
    }
    json devices = object_of(Devices{{full_device()}});
    devices["devices"][0]["firmware"] = "2.1";
    expect_decodes_to(devices.dump(), Decoded{Message{Devices{{full_device()}}}});
    json status = object_of(full_status());
    status["per_client"][1]["latency"] = 0.5;
    status["recording"]["format"] = 2;
    expect_decodes_to(status.dump(), Decoded{Message{full_status()}});
}

TEST(ProtoDecodeToleranceTest, UnknownClassesAreReportedWithTheirName) {
    expect_decodes_to(R"({"class":"FUTURE_THING","x":1})", UnknownClass{"FUTURE_THING"});
    expect_decodes_to(R"({"class":"sample","sensor":1})", UnknownClass{"sample"});  // case counts
    expect_decodes_to(R"({"class":""})", UnknownClass{""});
    // Without a usable "class" there is no message either (but it is still an object).
    expect_decodes_to(R"({"sensor":0,"t":1})", UnknownClass{""});
    expect_decodes_to(R"({"class":5})", UnknownClass{""});
    expect_decodes_to(R"({"class":["SAMPLE"]})", UnknownClass{""});
    expect_decodes_to("{}", UnknownClass{""});
}

TEST(ProtoDecodeToleranceTest, GarbageIsNotAnObject) {
    const std::string bad[] = {"",
                               "\n",
                               "not json",
                               "[1,2]",
                               "42",
                               "\"SAMPLE\"",
                               "null",
                               "true",
                               R"({"class":"SAMPLE","sensor":0)",                 // cut short
                               R"({"class":"GAP"} {"class":"GAP"})",              // two objects
                               R"({"class":"GAP"},)",                             // trailing text
                               R"({'class':'GAP'})",                              // not JSON quotes
                               "{\"class\":\"ERROR\",\"message\":\"\xff\xfe\"}",  // not UTF-8
                               std::string("{\"class\":\"GAP\"\0}", 16),
                               std::string(100000, '[')};
    for (const std::string& line : bad) {
        EXPECT_TRUE(std::holds_alternative<NotAnObject>(decode(line))) << line.substr(0, 80);
    }
}

TEST(ProtoDecodeToleranceTest, MissingFieldsKeepTheirDefaults) {
    for (const Message& m : default_messages()) {
        Message want = m;
        // The documented exceptions (codec.hpp): a banner without numbers is protocol 0.0, and
        // a stroke without a confidence was not lowered by anything.
        if (auto* v = std::get_if<Version>(&want)) {
            v->proto_major = 0;
            v->proto_minor = 0;
        }
        if (auto* s = std::get_if<Stroke>(&want)) {
            s->confidence = 1.0;
        }
        expect_decodes_to(std::string(R"({"class":")") + class_name(m) + "\"}", Decoded{want});
    }
}

/// A value of a type that the field encoded as `value` does not accept.
json wrong_type_for(const json& value) {
    if (value.is_boolean()) {
        return json::array();  // booleans take numbers and strings too
    }
    if (value.is_number()) {
        return "12";
    }
    if (value.is_string()) {
        return true;  // not a number either: USB IDs also take integers
    }
    if (value.is_array()) {
        return "x";
    }
    return json::array({1});
}

TEST(ProtoDecodeToleranceTest, NullOrAWrongTypeIsTheSameAsAnAbsentField) {
    for (const Message& m : full_messages()) {
        const json j = object_of(m);
        for (const auto& [key, value] : j.items()) {
            if (key == "class") {
                continue;
            }
            json absent = j;
            absent.erase(key);
            const Decoded want = decode(absent.dump());
            json null = j;
            null[key] = nullptr;
            expect_decodes_to(null.dump(), want);
            json wrong = j;
            wrong[key] = wrong_type_for(value);
            expect_decodes_to(wrong.dump(), want);
            // ... and the field did matter: without it the message is not the same.
            EXPECT_FALSE(want == Decoded{m}) << class_name(m) << "." << key;
        }
    }
}

TEST(ProtoDecodeToleranceTest, StrokeWithoutButtonEdgesDistanceOrConfidence) {
    Stroke want;
    want.stroke = 2;
    want.t_start = 1.0;
    want.t_end = 2.5;
    want.press = 1.0;  // the window stands in for the button edges
    want.release = 2.5;
    want.displacement = {0.03, 0.04, 0.5};
    want.distance = 0.05;  // horizontal length of the displacement
    want.confidence = 1.0;
    expect_decodes_to(
        R"({"class":"STROKE","stroke":2,"t_start":1.0,"t_end":2.5,"displacement":[0.03,0.04,0.5]})",
        Message{want});
}

TEST(ProtoDecodeToleranceTest, IntegersOutsideTheirRangeOrWithAFractionKeepTheDefault) {
    const auto stroke_number = [](std::string_view value) {
        const Decoded d = decode(std::string(R"({"class":"STROKE_START","sensor":1,"stroke":)") +
                                 std::string(value) + "}");
        const auto* m = std::get_if<Message>(&d);
        const auto* s = m != nullptr ? std::get_if<StrokeStart>(m) : nullptr;
        return s != nullptr ? s->stroke : 12345U;
    };
    EXPECT_EQ(stroke_number("4294967295"), 4294967295U);
    EXPECT_EQ(stroke_number("4294967296"), 0U);
    EXPECT_EQ(stroke_number("-1"), 0U);
    EXPECT_EQ(stroke_number("3.0"), 0U);
    EXPECT_EQ(stroke_number("3.5"), 0U);
    EXPECT_EQ(stroke_number("1e3"), 0U);
    EXPECT_EQ(stroke_number("\"3\""), 0U);

    Watch w;
    w.sensor = -1;  // the default, also the value the daemon sends for "all"
    expect_decodes_to(R"({"class":"WATCH","sensor":2147483648})", Message{w});
    w.sensor = -2147483647 - 1;
    expect_decodes_to(R"({"class":"WATCH","sensor":-2147483648})", Message{w});

    Gap g;
    g.first_seq = std::numeric_limits<std::uint64_t>::max();
    expect_decodes_to(
        R"({"class":"GAP","first_seq":18446744073709551615,"samples":18446744073709551616})",
        Message{g});
}

TEST(ProtoDecodeToleranceTest, NumbersBeyondADoubleMakeTheLineUnreadable) {
    // nlohmann-json refuses such literals ("number overflow"): no field could hold them anyway.
    for (const char* line : {R"({"class":"SAMPLE","t":1e400})",
                             R"({"class":"SAMPLE","acc":[-1e999,2,0]})",
                             R"({"class":"FUTURE","x":1e309})"}) {
        expect_decodes_to(line, NotAnObject{});
    }
    // An integer beyond 64 bits is still a number (a double), just not an integer.
    Sample s;
    s.t = 18446744073709551616.0;
    expect_decodes_to(
        R"({"class":"SAMPLE","t":18446744073709551616,"buttons":18446744073709551616})",
        Message{s});
}

TEST(ProtoDecodeToleranceTest, BooleansAlsoTakeNumbersAndStrings) {
    const auto activated = [](std::string_view value) {
        const Decoded d =
            decode(std::string(R"({"class":"DEVICE","activated":)") + std::string(value) + "}");
        const auto* m = std::get_if<Message>(&d);
        const auto* dev = m != nullptr ? std::get_if<Device>(m) : nullptr;
        EXPECT_NE(dev, nullptr) << value;
        return dev != nullptr && dev->activated;
    };
    EXPECT_TRUE(activated("true"));
    EXPECT_FALSE(activated("false"));
    EXPECT_TRUE(activated("1718000000.5"));  // gpsd: the time it was activated
    EXPECT_TRUE(activated("\"2024-06-10T08:00:00.000Z\""));
    EXPECT_FALSE(activated("0"));
    EXPECT_FALSE(activated("\"\""));
    EXPECT_FALSE(activated("null"));
    EXPECT_FALSE(activated("{}"));

    Position p;
    p.provisional = true;  // the default survives a value of no usable type
    expect_decodes_to(R"({"class":"POSITION","provisional":[false]})", Message{p});
    p.provisional = false;
    expect_decodes_to(R"({"class":"POSITION","provisional":0})", Message{p});
}

TEST(ProtoDecodeToleranceTest, UsbIdsAsHexStringsOrIntegers) {
    const auto vendor = [](std::string_view value) {
        const Decoded d =
            decode(std::string(R"({"class":"DEVICE","vendor_id":)") + std::string(value) + "}");
        const auto* m = std::get_if<Message>(&d);
        const auto* dev = m != nullptr ? std::get_if<Device>(m) : nullptr;
        return dev != nullptr ? dev->vendor_id : std::optional<std::uint16_t>(0xdead);
    };
    using Id = std::optional<std::uint16_t>;
    EXPECT_EQ(vendor("\"15a2\""), Id(0x15a2));
    EXPECT_EQ(vendor("\"15A2\""), Id(0x15a2));
    EXPECT_EQ(vendor("\"0x0038\""), Id(0x0038));
    EXPECT_EQ(vendor("\"8\""), Id(0x8));
    EXPECT_EQ(vendor("\"ffff\""), Id(0xffff));
    EXPECT_EQ(vendor("5538"), Id(5538));
    EXPECT_EQ(vendor("\"10000\""), Id());  // above ffff
    EXPECT_EQ(vendor("65536"), Id());
    EXPECT_EQ(vendor("-1"), Id());
    EXPECT_EQ(vendor("\"\""), Id());
    EXPECT_EQ(vendor("\"0x\""), Id());
    EXPECT_EQ(vendor("\"15a2 \""), Id());
    EXPECT_EQ(vendor("\"-1\""), Id());
    EXPECT_EQ(vendor("\"zstar\""), Id());
    EXPECT_EQ(vendor("5538.0"), Id());
}

TEST(ProtoDecodeToleranceTest, ListsKeepTheirWellFormedEntries) {
    Stroke s;
    s.confidence = 1.0;
    s.reasons = {"low_signal", "too_short"};
    s.path = std::vector<PathPoint>{{1, {2, 3, 4}}, {5, {6, 7, 8}}};
    expect_decodes_to(R"({"class":"STROKE","reasons":["low_signal",3,null,"too_short",["x"]],)"
                      R"("path":[[1,2,3,4],[1,2,3],"row",[1,"a",3,4],null,[5,6,7,8,9],{"t":1}]})",
                      Message{s});

    Device d;
    d.sensors = {0, 7};
    expect_decodes_to(R"({"class":"DEVICE","sensors":[0,-1,1.5,"2",7,4294967296,null]})",
                      Message{d});

    Device listed;
    listed.path = "/dev/ttyACM1";
    expect_decodes_to(R"({"class":"DEVICES","devices":[{"path":"/dev/ttyACM1"},3,"x",[],null,{}]})",
                      Message{Devices{{listed, Device{}}}});

    Status st;
    st.per_client = {ClientStatus{5, 0, 0, 0, 0}};
    expect_decodes_to(R"({"class":"STATUS","per_client":[{"id":5},7,[{"id":6}]]})", Message{st});

    Poll p;
    p.samples = {Sample{2, 0, {}, 0, false}};
    p.positions = {Position{}};
    expect_decodes_to(R"({"class":"POLL","samples":[{"sensor":2},1],"positions":[{},"p"]})",
                      Message{p});

    Sample short_acc;
    short_acc.acc = {1, 0, 0};
    expect_decodes_to(R"({"class":"SAMPLE","acc":[1]})", Message{short_acc});
    short_acc.acc = {1, 0, 3};
    expect_decodes_to(R"({"class":"SAMPLE","acc":[1,"y",3,4]})", Message{short_acc});
}

TEST(ProtoDecodeToleranceTest, OptionalMembersNeedAUsableField) {
    Status st;
    expect_decodes_to(R"({"class":"STATUS","igtl_clients":"3","recording":"yes"})", Message{st});
    expect_decodes_to(R"({"class":"STATUS","igtl_clients":-3,"recording":[{}]})", Message{st});
    st.igtl_clients = 0;
    st.recording = Recording{};  // an object, even an empty one, is a recording
    expect_decodes_to(R"({"class":"STATUS","igtl_clients":0,"recording":{}})", Message{st});

    Stroke s;
    s.confidence = 1.0;
    expect_decodes_to(R"({"class":"STROKE","path":{"t":[1]},"time":1718000000})", Message{s});
    s.path = std::vector<PathPoint>{};
    s.time = "";
    expect_decodes_to(R"({"class":"STROKE","path":[],"time":""})", Message{s});

    Device d;
    d.serial = "";
    expect_decodes_to(R"({"class":"DEVICE","serial":"","usb_port":12})", Message{d});
}

TEST(ProtoDecodeToleranceTest, DeepNestingInAnUnknownFieldIsHarmless) {
    const std::string deep = std::string(20000, '[') + std::string(20000, ']');
    expect_decodes_to(R"({"class":"GAP","sensor":1,"deep":)" + deep + "}",
                      Message{Gap{1, 0, 0, true}});
}

}  // namespace
}  // namespace zstar::proto
