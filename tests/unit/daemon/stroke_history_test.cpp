// StrokeHistory (?STROKES, 1.4): the ring keeps exactly the last K strokes, answers oldest
// first, filters by sensor, picks the line with or without path and shares it (no copy); and
// the `daemon.stroke_history` key.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "config.hpp"
#include "service.hpp"

namespace zstar::daemon::stroke_history_test {
namespace {

using Line = std::shared_ptr<const std::string>;

proto::StrokesRequest req(std::optional<std::uint32_t> last,
                          std::optional<int> sensor = std::nullopt,
                          std::optional<bool> path = std::nullopt) {
    return {last, sensor, path};
}

Line line(const std::string& text) {
    return std::make_shared<const std::string>(text + "\n");
}

/// Adds stroke `n` of `sensor`: "s<sensor>#<n>+path" and "s<sensor>#<n>".
void add(StrokeHistory& h, unsigned sensor, int n) {
    const std::string name = "s" + std::to_string(sensor) + "#" + std::to_string(n);
    h.add(sensor, line(name + "+path"), line(name));
}

std::vector<std::string> texts(const StrokeHistoryReply& reply) {
    std::vector<std::string> out;
    for (const auto& l : reply.lines) {
        out.push_back(l ? l->substr(0, l->size() - 1) : "<null>");
    }
    return out;
}

std::vector<std::string> names(unsigned sensor, int first, int last, const char* suffix = "") {
    std::vector<std::string> out;
    for (int n = first; n <= last; ++n) {
        out.push_back("s" + std::to_string(sensor) + "#" + std::to_string(n) + suffix);
    }
    return out;
}

TEST(StrokeHistoryTest, KeepsExactlyTheLastKOldestFirst) {
    constexpr std::size_t kK = 8;
    StrokeHistory h(kK);
    for (int n = 1; n <= static_cast<int>(kK) + 5; ++n) {
        add(h, 0, n);
    }
    EXPECT_EQ(h.size(), kK);
    const StrokeHistoryReply all = h.select(proto::StrokesRequest{});
    EXPECT_EQ(all.limit, kK);
    EXPECT_EQ(texts(all), names(0, 6, 13, "+path"));
    // `last` takes the most recent ones, still oldest first; more than kept means all kept.
    EXPECT_EQ(texts(h.select(req(3))), names(0, 11, 13, "+path"));
    EXPECT_EQ(texts(h.select(req(1000))), names(0, 6, 13, "+path"));
    EXPECT_EQ(texts(h.select(req(2, std::nullopt, false))), names(0, 12, 13));
}

TEST(StrokeHistoryTest, FiltersBySensorAmongTheKeptOnes) {
    StrokeHistory h(6);
    for (int n = 1; n <= 5; ++n) {
        add(h, 0, n);
        add(h, 2, n);
    }
    // The ring holds the last 6 strokes of all sensors together: 0#3, 2#3 ... 2#5.
    EXPECT_EQ(texts(h.select(req(std::nullopt, 2, false))), names(2, 3, 5));
    EXPECT_EQ(texts(h.select(req(2, 0, false))), names(0, 4, 5));
    EXPECT_TRUE(h.select(req(std::nullopt, 1)).lines.empty());
    EXPECT_EQ(h.select(req(std::nullopt, -1)).lines.size(), 6U);
}

TEST(StrokeHistoryTest, SharesTheBroadcastLines) {
    StrokeHistory h(2);
    const Line with = line("with");
    const Line without = line("without");
    h.add(1, with, without);
    EXPECT_EQ(h.select(proto::StrokesRequest{}).lines.at(0).get(), with.get());
    EXPECT_EQ(h.select(req(std::nullopt, std::nullopt, false)).lines.at(0).get(), without.get());
    // A stroke without a short line (none made) gives its only line either way.
    h.add(1, with, nullptr);
    EXPECT_EQ(h.select(req(std::nullopt, std::nullopt, false)).lines.at(1).get(), with.get());
}

TEST(StrokeHistoryTest, CapacityZeroKeepsNothing) {
    StrokeHistory h(0);
    add(h, 0, 1);
    EXPECT_EQ(h.size(), 0U);
    const StrokeHistoryReply r = h.select(req(5));
    EXPECT_TRUE(r.lines.empty());
    EXPECT_EQ(r.limit, 0U);
}

TEST(StrokeHistoryTest, ConfigKeySetsTheCapacity) {
    std::string level;
    ServiceOptions defaults;
    EXPECT_EQ(defaults.stroke_history, 32U);
    for (const auto& [text, want] :
         {std::pair<const char*, std::size_t>{"0", 0}, {"5", 5}, {"1024", 1024}}) {
        ServiceOptions o;
        apply_daemon_config(
            ConfigFile::parse(std::string("[daemon]\nstroke_history = ") + text + "\n", "h.ini"),
            o,
            level);
        EXPECT_EQ(o.stroke_history, want) << text;
    }
    for (const char* text : {"-1", "1025", "many"}) {
        ServiceOptions o;
        EXPECT_THROW(apply_daemon_config(
                         ConfigFile::parse(std::string("[daemon]\nstroke_history = ") + text + "\n",
                                           "h.ini"),
                         o,
                         level),
                     ConfigError)
            << text;
    }
}

}  // namespace
}  // namespace zstar::daemon::stroke_history_test
