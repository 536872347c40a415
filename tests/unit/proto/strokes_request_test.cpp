// ?STROKES (1.4): parse_request of every field and its bad values, encode() and the round trip
// through the daemon's LineDecoder, and the STROKES summary message.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/proto/codec.hpp"
#include "zstar/proto/requests.hpp"

namespace zstar::proto::strokes_request_test {
namespace {

std::string reason_of(const Request& r) {
    const auto* b = std::get_if<BadRequest>(&r);
    return b != nullptr ? b->reason : std::string("<not a BadRequest>");
}

StrokesRequest strokes_of(std::string_view line) {
    const Request r = parse_request(line);
    EXPECT_TRUE(std::holds_alternative<StrokesRequest>(r)) << line << ": " << reason_of(r);
    return std::holds_alternative<StrokesRequest>(r) ? std::get<StrokesRequest>(r)
                                                     : StrokesRequest{};
}

/// A request with only the members `set` gives values to.
template <typename Set>
StrokesRequest strokes_with(Set set) {
    StrokesRequest r;
    set(r);
    return r;
}

TEST(StrokesRequestTest, BareAndEmptyBodyTakeTheDefaults) {
    EXPECT_EQ(strokes_of("?STROKES;"), StrokesRequest{});
    EXPECT_EQ(strokes_of("?STROKES={};"), StrokesRequest{});
    EXPECT_EQ(strokes_of("  ?STROKES={ }  ;\r"), StrokesRequest{});
}

TEST(StrokesRequestTest, EveryField) {
    const StrokesRequest all = strokes_of(R"(?STROKES={"last":5,"sensor":3,"path":false};)");
    EXPECT_EQ(all.last, 5U);
    EXPECT_EQ(all.sensor, 3);
    EXPECT_EQ(all.path, false);
    EXPECT_EQ(strokes_of(R"(?STROKES={"last":1};)").last, 1U);
    EXPECT_EQ(strokes_of(R"(?STROKES={"last":4294967295};)").last, 4294967295U);
    EXPECT_EQ(strokes_of(R"(?STROKES={"sensor":-1};)").sensor, -1);
    EXPECT_EQ(strokes_of(R"(?STROKES={"sensor":15};)").sensor, 15);
    EXPECT_EQ(strokes_of(R"(?STROKES={"path":true};)").path, true);
    // Unknown fields are ignored (forward compatibility), as in WATCH.
    EXPECT_EQ(strokes_of(R"(?STROKES={"last":2,"since":12,"future":[1,{}]};)").last, 2U);
}

TEST(StrokesRequestTest, BadValuesAreRefusedNamingTheField) {
    for (const char* line : {R"(?STROKES={"last":0};)",
                             R"(?STROKES={"last":-1};)",
                             R"(?STROKES={"last":2.0};)",
                             R"(?STROKES={"last":1.5};)",
                             R"(?STROKES={"last":"3"};)",
                             R"(?STROKES={"last":null};)",
                             R"(?STROKES={"last":true};)",
                             R"(?STROKES={"last":4294967296};)",
                             R"(?STROKES={"last":99999999999999999999999};)",
                             R"(?STROKES={"last":1e300};)"}) {
        const std::string reason = reason_of(parse_request(line));
        EXPECT_NE(reason.find("STROKES"), std::string::npos) << line << ": " << reason;
        EXPECT_NE(reason.find("\"last\""), std::string::npos) << line << ": " << reason;
    }
    for (const char* line : {R"(?STROKES={"sensor":16};)",
                             R"(?STROKES={"sensor":-2};)",
                             R"(?STROKES={"sensor":0.0};)",
                             R"(?STROKES={"sensor":"0"};)",
                             R"(?STROKES={"sensor":18446744073709551615};)"}) {
        const std::string reason = reason_of(parse_request(line));
        EXPECT_NE(reason.find("STROKES: \"sensor\""), std::string::npos) << line << ": " << reason;
    }
    for (const char* line : {R"(?STROKES={"path":1};)", R"(?STROKES={"path":"no"};)"}) {
        const std::string reason = reason_of(parse_request(line));
        EXPECT_NE(reason.find("STROKES: \"path\""), std::string::npos) << line << ": " << reason;
    }
    EXPECT_NE(reason_of(parse_request(R"(?STROKES={"last":2;)")).find("JSON"), std::string::npos);
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request(R"(?STROKES=[2];)")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("?STROKES")));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(parse_request("?strokes;")));
}

TEST(StrokesRequestTest, EncodesOnlyTheFieldsThatAreSet) {
    EXPECT_EQ(encode(StrokesRequest{}), "?STROKES;\n");
    EXPECT_EQ(encode(strokes_with([](StrokesRequest& r) { r.last = 3; })),
              "?STROKES={\"last\":3};\n");
    EXPECT_EQ(encode(StrokesRequest{.last = 8, .sensor = 1, .path = false}),
              "?STROKES={\"last\":8,\"sensor\":1,\"path\":false};\n");
}

TEST(StrokesRequestTest, EveryCombinationParsesBackThroughTheDaemonsLineDecoder) {
    const std::vector<std::optional<std::uint32_t>> lasts{std::nullopt, 1U, 32U, 4294967295U};
    const std::vector<std::optional<int>> sensors{std::nullopt, -1, 0, 15};
    const std::vector<std::optional<bool>> paths{std::nullopt, false, true};
    for (const auto& last : lasts) {
        for (const auto& sensor : sensors) {
            for (const auto& path : paths) {
                const StrokesRequest r{last, sensor, path};
                const std::string line = encode(r);
                LineDecoder lines;
                lines.feed(std::span<const char>(line.data(), line.size()));
                const auto item = lines.next();
                ASSERT_TRUE(item.has_value()) << line;
                EXPECT_EQ(item->status, LineDecoder::Status::Line);
                const Request parsed = parse_request(item->line);
                EXPECT_TRUE(parsed == Request{r}) << line << ": " << reason_of(parsed);
                EXPECT_FALSE(lines.next().has_value());
            }
        }
    }
}

TEST(StrokesRequestTest, OutOfRangeValuesAreSentAndRefusedByTheDaemon) {
    EXPECT_TRUE(std::holds_alternative<BadRequest>(
        parse_request(encode(strokes_with([](StrokesRequest& r) { r.last = 0; })))));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(
        parse_request(encode(strokes_with([](StrokesRequest& r) { r.sensor = 16; })))));
}

TEST(StrokesRequestTest, TheSummaryMessageRoundTrips) {
    EXPECT_EQ(encode(Message{Strokes{5, 32}}),
              "{\"class\":\"STROKES\",\"count\":5,\"limit\":32}\n");
    EXPECT_STREQ(class_name(Message{Strokes{}}), "STROKES");
    // PROTOCOL.md's example, written by hand.
    const Decoded d = decode(R"({"class":"STROKES","count":5,"limit":32})");
    EXPECT_TRUE((d == Decoded{Message{Strokes{5, 32}}}));
    // Tolerant as every class: wrong types keep the default, unknown fields are ignored.
    EXPECT_TRUE(decode(R"({"class":"STROKES","count":-1,"limit":"32","more":1})") ==
                Decoded{Message{Strokes{}}});
}

}  // namespace
}  // namespace zstar::proto::strokes_request_test
