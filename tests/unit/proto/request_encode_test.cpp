// encode(Request): the exact request lines, only the fields that are set, and
// parse_request(encode(r)) == r through the daemon's own LineDecoder.
#include <array>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include "zstar/proto/requests.hpp"

namespace zstar::proto {
namespace {

/// What the daemon makes of `line`: split by its LineDecoder, then parsed.
std::vector<Request> as_daemon_reads(const std::string& line) {
    LineDecoder lines;
    lines.feed(std::span<const char>(line.data(), line.size()));
    std::vector<Request> out;
    while (auto item = lines.next()) {
        EXPECT_EQ(item->status, LineDecoder::Status::Line);
        out.push_back(parse_request(item->line));
    }
    EXPECT_EQ(lines.buffered(), 0U) << "no newline at the end of " << line;
    return out;
}

/// A WatchRequest with only the members `set` gives values to (GCC warns about partial
/// designated initializers).
template <typename Set>
WatchRequest watch_with(Set set) {
    WatchRequest w;
    set(w);
    return w;
}

void expect_round_trip(const Request& r) {
    const std::string line = encode(r);
    ASSERT_FALSE(line.empty());
    EXPECT_EQ(line.find('\n'), line.size() - 1) << line;
    const std::vector<Request> parsed = as_daemon_reads(line);
    ASSERT_EQ(parsed.size(), 1U) << line;
    EXPECT_TRUE(parsed[0] == r) << line;
}

TEST(RequestEncodeTest, EveryRequestLine) {
    EXPECT_EQ(encode(DevicesRequest{}), "?DEVICES;\n");
    EXPECT_EQ(encode(StatusRequest{}), "?STATUS;\n");
    EXPECT_EQ(encode(PollRequest{}), "?POLL;\n");
    EXPECT_EQ(encode(VersionRequest{}), "?VERSION;\n");
    EXPECT_EQ(encode(StatusRequest{.clients = true}), "?STATUS={\"clients\":true};\n");
    // No field set is still a body: a bare ?WATCH; would mean {"enable":true}.
    EXPECT_EQ(encode(WatchRequest{}), "?WATCH={};\n");
    const WatchRequest all{.enable = true,
                           .samples = false,
                           .positions = true,
                           .strokes = false,
                           .sensor = 3,
                           .rate = 12.5,
                           .path = true};
    EXPECT_EQ(encode(all),
              "?WATCH={\"enable\":true,\"samples\":false,\"positions\":true,\"strokes\":false,"
              "\"path\":true,\"sensor\":3,\"rate\":12.5};\n");
}

TEST(RequestEncodeTest, OnlyTheFieldsThatAreSet) {
    EXPECT_EQ(encode(watch_with([](WatchRequest& w) { w.samples = true; })),
              "?WATCH={\"samples\":true};\n");
    EXPECT_EQ(encode(watch_with([](WatchRequest& w) { w.sensor = -1; })),
              "?WATCH={\"sensor\":-1};\n");
    EXPECT_EQ(encode(watch_with([](WatchRequest& w) { w.rate = 0.0; })),
              "?WATCH={\"rate\":0.0};\n");
    EXPECT_EQ(encode(watch_with([](WatchRequest& w) {
                  w.path = false;
                  w.enable = false;
              })),
              "?WATCH={\"enable\":false,\"path\":false};\n");
}

TEST(RequestEncodeTest, BadRequestIsABlankLineTheDaemonIgnores) {
    EXPECT_EQ(encode(BadRequest{"anything"}), "\n");
    LineDecoder lines;
    lines.feed(std::span<const char>("\n", 1));
    const auto item = lines.next();
    ASSERT_TRUE(item);
    EXPECT_TRUE(item->line.empty());  // client_server.cpp skips blank lines unanswered
}

TEST(RequestEncodeTest, EveryRequestParsesBack) {
    std::set<std::size_t> kinds;
    const std::vector<Request> requests = {DevicesRequest{},
                                           StatusRequest{},
                                           StatusRequest{.clients = true},
                                           PollRequest{},
                                           VersionRequest{},
                                           StrokesRequest{},
                                           StrokesRequest{.last = 3, .sensor = 0, .path = false},
                                           WatchRequest{},
                                           watch_with([](WatchRequest& w) { w.enable = true; })};
    for (const Request& r : requests) {
        kinds.insert(r.index());
        expect_round_trip(r);
    }
    // Every request a client can send (all but BadRequest) is covered.
    EXPECT_EQ(kinds.size(), std::variant_size_v<Request> - 1);
}

TEST(RequestEncodeTest, EveryCombinationOfWatchFieldsParsesBack) {
    const std::array<std::optional<bool>, 3> flags{std::nullopt, false, true};
    const std::array<std::optional<int>, 4> sensors{std::nullopt, -1, 0, 15};
    const std::array<std::optional<double>, 5> rates{std::nullopt, 0.0, 0.1, 12.5, 1000.0};
    int n = 0;
    for (const auto& enable : flags) {
        for (const auto& samples : flags) {
            for (const auto& positions : flags) {
                for (const auto& strokes : flags) {
                    for (const auto& path : flags) {
                        for (const auto& sensor : sensors) {
                            for (const auto& rate : rates) {
                                expect_round_trip(WatchRequest{
                                    enable, samples, positions, strokes, sensor, rate, path});
                                ++n;
                            }
                        }
                    }
                }
            }
        }
    }
    EXPECT_EQ(n, 243 * 4 * 5);
}

TEST(RequestEncodeTest, RatesKeepEveryDigit) {
    for (const double rate : {1.0 / 3.0, 999.9999999999999, 5e-324, 0.1 + 0.2}) {
        expect_round_trip(watch_with([rate](WatchRequest& w) { w.rate = rate; }));
    }
}

TEST(RequestEncodeTest, OutOfRangeValuesAreSentAndRefusedByTheDaemon) {
    const std::vector<Request> refused =
        as_daemon_reads(encode(watch_with([](WatchRequest& w) { w.sensor = 16; })) +
                        encode(watch_with([](WatchRequest& w) { w.rate = 1000.5; })));
    ASSERT_EQ(refused.size(), 2U);
    EXPECT_TRUE(std::holds_alternative<BadRequest>(refused[0]));
    EXPECT_TRUE(std::holds_alternative<BadRequest>(refused[1]));
}

}  // namespace
}  // namespace zstar::proto
