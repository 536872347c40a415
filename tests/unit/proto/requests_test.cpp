// Client requests: parse_request (every request, WATCH fields, hostile input) and LineDecoder.
#include "zstar/proto/requests.hpp"

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace zstar::proto {
namespace {

std::string reason_of(const Request& r) {
    const auto* b = std::get_if<BadRequest>(&r);
    return b != nullptr ? b->reason : std::string("<not a BadRequest>");
}

WatchRequest watch_of(std::string_view line) {
    const Request r = parse_request(line);
    EXPECT_TRUE(std::holds_alternative<WatchRequest>(r)) << line << ": " << reason_of(r);
    return std::holds_alternative<WatchRequest>(r) ? std::get<WatchRequest>(r) : WatchRequest{};
}

TEST(ParseRequestTest, EveryRequestName) {
    EXPECT_TRUE(std::holds_alternative<DevicesRequest>(parse_request("?DEVICES;")));
    EXPECT_TRUE(std::holds_alternative<StatusRequest>(parse_request("?STATUS;")));
    EXPECT_TRUE(std::holds_alternative<PollRequest>(parse_request("?POLL;")));
    EXPECT_TRUE(std::holds_alternative<VersionRequest>(parse_request("?VERSION;")));
    EXPECT_TRUE(std::holds_alternative<WatchRequest>(parse_request("?WATCH;")));
    EXPECT_TRUE(std::holds_alternative<StatusRequest>(parse_request("?STATUS={};")));
}

StatusRequest status_of(std::string_view line) {
    const Request r = parse_request(line);
    EXPECT_TRUE(std::holds_alternative<StatusRequest>(r)) << line << ": " << reason_of(r);
    return std::holds_alternative<StatusRequest>(r) ? std::get<StatusRequest>(r) : StatusRequest{};
}

// 1.2: the list of every client only on request; a 1.1 ?STATUS; is the short form.
TEST(ParseRequestTest, StatusClientsField) {
    EXPECT_FALSE(status_of("?STATUS;").clients);
    EXPECT_FALSE(status_of("?STATUS={};").clients);
    EXPECT_TRUE(status_of(R"(?STATUS={"clients":true};)").clients);
    EXPECT_FALSE(status_of(R"(?STATUS={"clients":false};)").clients);
    EXPECT_TRUE(status_of(R"( ?STATUS={ "clients" : true , "future":[1] } ; )").clients);
    for (const char* line : {R"(?STATUS={"clients":1};)",
                             R"(?STATUS={"clients":"yes"};)",
                             R"(?STATUS={"clients":null};)"}) {
        const std::string reason = reason_of(parse_request(line));
        EXPECT_NE(reason.find("STATUS"), std::string::npos) << line << ": " << reason;
        EXPECT_NE(reason.find("clients"), std::string::npos) << line << ": " << reason;
    }
    EXPECT_NE(reason_of(parse_request(R"(?STATUS={"clients":tru};)")).find("JSON"),
              std::string::npos);
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(R"(?STATUS=[true];)")));
}

TEST(ParseRequestTest, BareWatchEnables) {
    const auto w = watch_of("?WATCH;");
    EXPECT_EQ(w.enable, true);
    EXPECT_FALSE(w.samples.has_value());
    EXPECT_FALSE(w.rate.has_value());
}

TEST(ParseRequestTest, WatchFields) {
    const auto w =
        watch_of(R"(?WATCH={"enable":true,"samples":false,"positions":true,"strokes":false,)"
                 R"("sensor":3,"rate":12.5,"path":false};)");
    EXPECT_EQ(w.enable, true);
    EXPECT_EQ(w.samples, false);
    EXPECT_EQ(w.positions, true);
    EXPECT_EQ(w.strokes, false);
    EXPECT_EQ(w.sensor, 3);
    EXPECT_EQ(w.rate, 12.5);
    EXPECT_EQ(w.path, false);

    const auto partial = watch_of(R"(?WATCH={"samples":true};)");
    EXPECT_FALSE(partial.enable.has_value());
    EXPECT_EQ(partial.samples, true);
    EXPECT_FALSE(partial.sensor.has_value());

    EXPECT_EQ(watch_of(R"(?WATCH={"sensor":-1};)").sensor, -1);
    EXPECT_EQ(watch_of(R"(?WATCH={"sensor":15};)").sensor, 15);
    EXPECT_EQ(watch_of(R"(?WATCH={"rate":0};)").rate, 0.0);
    EXPECT_EQ(watch_of(R"(?WATCH={"rate":120};)").rate, 120.0);
}

TEST(ParseRequestTest, UnknownFieldsAreIgnored) {
    const auto w = watch_of(R"(?WATCH={"enable":true,"future":{"x":[1,2]},"json":"yes"};)");
    EXPECT_EQ(w.enable, true);
}

TEST(ParseRequestTest, SurroundingWhitespaceIsTolerated) {
    EXPECT_TRUE(std::holds_alternative<PollRequest>(parse_request("  ?POLL;\t\r")));
    EXPECT_EQ(watch_of(" ?WATCH={ \"enable\" : true } ; ").enable, true);
}

TEST(ParseRequestTest, WrongTypesNameTheField) {
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"rate":"x"};)")).find("rate"), std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"sensor":99};)")).find("sensor"),
              std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"sensor":-2};)")).find("sensor"),
              std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"sensor":1.5};)")).find("sensor"),
              std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"sensor":"1"};)")).find("sensor"),
              std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"enable":1};)")).find("enable"),
              std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"samples":null};)")).find("samples"),
              std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"path":"no"};)")).find("path"), std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"rate":-1};)")).find("rate"), std::string::npos);
}

TEST(ParseRequestTest, HugeNumbersAreRefused) {
    EXPECT_NE(
        reason_of(parse_request(R"(?WATCH={"sensor":99999999999999999999999};)")).find("sensor"),
        std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"sensor":18446744073709551615};)")).find("sensor"),
              std::string::npos);
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"sensor":-9223372036854775808};)")).find("sensor"),
              std::string::npos);
    // Out of double range: refused (as malformed JSON or as an invalid rate).
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(R"(?WATCH={"rate":1e999};)")));
    EXPECT_NE(reason_of(parse_request(R"(?WATCH={"rate":1e300};)")).find("rate"),
              std::string::npos);
}

TEST(ParseRequestTest, MalformedJson) {
    for (const char* line : {R"(?WATCH={"enable":true;)",
                             R"(?WATCH={;)",
                             R"(?WATCH=;)",
                             R"(?WATCH={"enable":true}};)",
                             R"(?WATCH={"enable":tru};)",
                             "?WATCH={\"a\":\"\xff\"};"}) {
        const auto r = parse_request(line);
        ASSERT_TRUE(std::holds_alternative<BadRequest>(r)) << line;
        EXPECT_NE(reason_of(r).find("JSON"), std::string::npos) << line << ": " << reason_of(r);
    }
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(R"(?WATCH=[1,2];)")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(R"(?WATCH=true;)")));
}

TEST(ParseRequestTest, TrailingSemicolonIsRequired) {
    EXPECT_NE(reason_of(parse_request("?POLL")).find("';'"), std::string::npos);
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(R"(?WATCH={"enable":true})")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(R"(?WATCH={"enable":true};;)")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("?POLL;;")));
}

TEST(ParseRequestTest, UnknownAndMisspelledNames) {
    EXPECT_EQ(reason_of(parse_request("?FOO;")), "unknown request ?FOO");
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("?watch;")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("?;")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("POLL;")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(";")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("?")));
}

TEST(ParseRequestTest, ErrorTextIsBoundedAndPrintable) {
    const std::string name = "?" + std::string(3000, 'A') + "\x01\x7f;";
    const std::string reason = reason_of(parse_request(name));
    EXPECT_LT(reason.size(), 80U);
    for (char c : reason) {
        EXPECT_TRUE(c >= 0x20 && c < 0x7f);
    }
    const std::string binary("?\0\n\xfe;", 5);
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(binary)));
}

std::vector<LineDecoder::Item> drain(LineDecoder& d) {
    std::vector<LineDecoder::Item> items;
    while (auto item = d.next()) {
        items.push_back(std::move(*item));
    }
    return items;
}

void feed(LineDecoder& d, std::string_view s) {
    d.feed(std::span<const char>(s.data(), s.size()));
}

TEST(LineDecoderTest, SplitAtEveryOffset) {
    const std::string stream = "?WATCH={\"enable\":true};\r\n?POLL;\n\n?STATUS;\n";
    for (std::size_t cut = 0; cut <= stream.size(); ++cut) {
        LineDecoder d;
        feed(d, std::string_view(stream).substr(0, cut));
        auto items = drain(d);
        feed(d, std::string_view(stream).substr(cut));
        for (auto& item : drain(d)) {
            items.push_back(std::move(item));
        }
        ASSERT_EQ(items.size(), 4U) << "cut at " << cut;
        EXPECT_EQ(items[0].line, "?WATCH={\"enable\":true};");
        EXPECT_EQ(items[1].line, "?POLL;");
        EXPECT_EQ(items[2].line, "");
        EXPECT_EQ(items[3].line, "?STATUS;");
        for (const auto& item : items) {
            EXPECT_EQ(item.status, LineDecoder::Status::Line);
        }
        EXPECT_EQ(d.buffered(), 0U);
    }
}

TEST(LineDecoderTest, ByteAtATime) {
    const std::string stream = "?POLL;\r\n?VERSION;\n?DEV";
    LineDecoder d;
    std::vector<std::string> lines;
    for (char c : stream) {
        d.feed(std::span<const char>(&c, 1));
        for (auto& item : drain(d)) {
            lines.push_back(item.line);
        }
    }
    EXPECT_EQ(lines, (std::vector<std::string>{"?POLL;", "?VERSION;"}));
    EXPECT_EQ(d.buffered(), 4U);
}

TEST(LineDecoderTest, OverlongLineReportedOnceAndNextLineIntact) {
    LineDecoder d(16);
    feed(d, "?POLL;\n");
    feed(d, std::string(10, 'x'));
    feed(d, std::string(10, 'y'));  // now 20 > 16: overlong
    feed(d, std::string(100, 'z'));
    feed(d, "zz\n?STATUS;\n");
    const auto items = drain(d);
    ASSERT_EQ(items.size(), 3U);
    EXPECT_EQ(items[0].line, "?POLL;");
    EXPECT_EQ(items[1].status, LineDecoder::Status::Overlong);
    EXPECT_EQ(items[2].status, LineDecoder::Status::Line);
    EXPECT_EQ(items[2].line, "?STATUS;");
}

TEST(LineDecoderTest, LimitIsExactAndCrDoesNotCount) {
    LineDecoder d(8);
    feed(d, "12345678\n12345678\r\n123456789\n1234567\r\r\n");
    const auto items = drain(d);
    ASSERT_EQ(items.size(), 4U);
    EXPECT_EQ(items[0].line, "12345678");
    EXPECT_EQ(items[1].line, "12345678");
    EXPECT_EQ(items[2].status, LineDecoder::Status::Overlong);
    EXPECT_EQ(items[3].line, "1234567\r");  // only one '\r' is removed
}

TEST(LineDecoderTest, TwoOverlongLinesInOneFeed) {
    LineDecoder d(4);
    feed(d, "aaaaaaaa\nbbbbbbbbbb\nok\n");
    const auto items = drain(d);
    ASSERT_EQ(items.size(), 3U);
    EXPECT_EQ(items[0].status, LineDecoder::Status::Overlong);
    EXPECT_EQ(items[1].status, LineDecoder::Status::Overlong);
    EXPECT_EQ(items[2].line, "ok");
}

TEST(LineDecoderTest, MemoryBoundedAfterOneMebibyteWithoutNewline) {
    LineDecoder d;
    const std::string chunk(4096, 'A');
    std::size_t overlong = 0;
    for (int i = 0; i < 256; ++i) {
        feed(d, chunk);
        EXPECT_LE(d.buffered(), kMaxRequestBytes + 1);
        for (const auto& item : drain(d)) {
            EXPECT_EQ(item.status, LineDecoder::Status::Overlong);
            ++overlong;
        }
    }
    EXPECT_EQ(overlong, 1U);
    EXPECT_EQ(d.buffered(), 0U);
    EXPECT_EQ(d.skipping(), 256U * 4096U);
    feed(d, "tail\n?POLL;\n");
    EXPECT_EQ(d.skipping(), 0U);
    const auto items = drain(d);
    ASSERT_EQ(items.size(), 1U);
    EXPECT_EQ(items[0].line, "?POLL;");

    LineDecoder whole;
    const std::string mib(1 << 20, 'B');
    feed(whole, mib);
    EXPECT_EQ(whole.buffered(), 0U);
    EXPECT_EQ(drain(whole).size(), 1U);
}

}  // namespace
}  // namespace zstar::proto
