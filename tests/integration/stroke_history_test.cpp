// The stroke history end to end (?STROKES, 1.4): Service on the fake receiver over a real pty,
// real Unix-socket clients, and the zstarctl binary. The history is the broadcast lines
// themselves (the last K, oldest first), reaches a client that reads late however far past the
// reply bound it is, and `zstarctl plot --last N` draws it without waiting for new strokes.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/fake/stick_emulator.hpp"
#include "zstar/proto/codec.hpp"

#include "in_process_daemon.hpp"
#include "process.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

using test::simulated_burst;

/// How many strokes the offline pipeline finds in the same bytes.
std::size_t offline_stroke_count(const std::vector<std::uint8_t>& bytes) {
    return test::offline_strokes(bytes).size();
}

/// The STROKE lines of a ?STROKES answer, up to its STROKES summary (other classes, such as
/// DEVICE events, are skipped). Empty summary: none came within `timeout`.
struct History {
    std::vector<std::string> strokes;
    json summary;
    std::size_t bytes = 0;
};
History read_history(test::SocketClient& c, std::chrono::milliseconds timeout = 10s) {
    History h;
    while (auto line = c.read_line(timeout)) {
        const std::string cls = test::json_class(*line);
        if (cls == "STROKE") {
            h.bytes += line->size() + 1;
            h.strokes.push_back(*line);
        } else if (cls == "STROKES") {
            h.summary = json::parse(*line);
            break;
        } else {
            EXPECT_NE(cls, "ERROR") << *line;
        }
    }
    return h;
}

class StrokeHistoryE2ETest : public test::InProcessDaemonTest {
protected:
    void SetUp() override {
        InProcessDaemonTest::SetUp();
        if (IsSkipped()) {
            return;
        }
        bytes_ = simulated_burst(40, 5);
        expected_ = offline_stroke_count(bytes_);
        ASSERT_GE(expected_, 10U);
    }

    /// Starts the daemon and the stick (the burst at full speed, then no strokes at all), and
    /// returns every STROKE line a watcher got, as sent: the daemon has made them all.
    std::vector<std::string> run_the_strokes() {
        start_daemon();
        auto watcher = this->watcher(R"({"enable":true,"positions":false})");
        fake::PtyStickOptions o;
        o.pacing = fake::Pacing::Fast;
        o.burst_bytes = bytes_;
        start_stick(o, fake::constant_source());
        std::vector<std::string> live;
        while (live.size() < expected_) {
            auto line = watcher->read_class("STROKE", 10s);
            if (!line) {
                ADD_FAILURE() << "after " << live.size() << " strokes";
                break;
            }
            live.push_back(*line);
        }
        return live;
    }

    std::vector<std::uint8_t> bytes_;
    std::size_t expected_ = 0;
};

/// K + 5 strokes made: the history is exactly the last K broadcast lines, byte for byte, oldest
/// first; `last`, `path` and `sensor` select from it.
TEST_F(StrokeHistoryE2ETest, IsTheLastKBroadcastLinesOldestFirst) {
    const std::size_t k = expected_ - 5;
    options_.stroke_history = k;
    const std::vector<std::string> live = run_the_strokes();
    ASSERT_EQ(live.size(), expected_);
    auto c = client();  // not watching: the history does not need WATCH
    c->send("?STROKES;");
    const History all = read_history(*c);
    ASSERT_EQ(all.strokes.size(), k);
    EXPECT_TRUE(std::equal(
        all.strokes.begin(), all.strokes.end(), live.end() - static_cast<std::ptrdiff_t>(k)));
    EXPECT_EQ(all.summary, json({{"class", "STROKES"}, {"count", k}, {"limit", k}}));
    EXPECT_TRUE(json::parse(all.strokes.front()).contains("path"));

    c->send(R"(?STROKES={"last":2,"path":false};)");
    const History two = read_history(*c);
    ASSERT_EQ(two.strokes.size(), 2U);
    for (std::size_t i = 0; i < 2; ++i) {
        json want = json::parse(live[live.size() - 2 + i]);
        want.erase("path");
        EXPECT_EQ(json::parse(two.strokes[i]), want);
    }
    EXPECT_EQ(two.summary["count"], 2);

    c->send(R"(?STROKES={"sensor":1};)");  // the stick has one sensor, 0
    const History none = read_history(*c);
    EXPECT_TRUE(none.strokes.empty());
    EXPECT_EQ(none.summary, json({{"class", "STROKES"}, {"count", 0}, {"limit", k}}));
    c->send(R"(?STROKES={"sensor":0,"last":1};)");
    const History one = read_history(*c);
    ASSERT_EQ(one.strokes.size(), 1U);
    EXPECT_EQ(one.strokes[0], live.back());
}

/// The default history (32) of every stroke with its path is far over the 32 KiB bound on a
/// client's replies: a client that reads late still gets it whole and stays connected.
TEST_F(StrokeHistoryE2ETest, LargerThanTheReplyBoundReachesAClientThatReadsLate) {
    const std::vector<std::string> live = run_the_strokes();
    ASSERT_EQ(live.size(), expected_);
    ASSERT_LE(live.size(), options_.stroke_history);
    std::size_t live_bytes = 0;
    for (const auto& l : live) {
        live_bytes += l.size() + 1;
    }
    ASSERT_GT(live_bytes, 2 * options_.clients.max_reply_bytes);
    auto late = client(/*receive_buffer=*/4096);
    late->send("?STROKES;");
    // Not read yet: the daemon holds most of it for this client (or has dropped the client).
    auto monitor = client();
    std::uint64_t held = 0;
    std::uint64_t dropped = 0;
    ASSERT_TRUE(test::wait_until(
        [&] {
            monitor->send(R"(?STATUS={"clients":true};)");
            const auto status = monitor->read_class("STATUS", 2s);
            if (!status) {
                return false;
            }
            const json s = json::parse(*status);
            dropped = s["clients_dropped"].get<std::uint64_t>();
            for (const auto& pc : s["per_client"]) {
                held = std::max(held, pc["queued_bytes"].get<std::uint64_t>());
            }
            if (dropped == 0 && held <= options_.clients.max_reply_bytes) {
                std::this_thread::sleep_for(150ms);  // within the request rate
                return false;
            }
            return true;
        },
        10s));
    EXPECT_EQ(dropped, 0U);
    EXPECT_GT(held, options_.clients.max_reply_bytes);
    const History h = read_history(*late);
    EXPECT_EQ(h.strokes, live);
    EXPECT_EQ(h.bytes, live_bytes);
    EXPECT_EQ(h.summary["count"], live.size());
    EXPECT_FALSE(late->closed_by_peer());
}

std::string slurp_file(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

/// `zstarctl plot --last 3` against a daemon that has made its strokes (and makes no more):
/// the SVG of the last three is written at once.
TEST_F(StrokeHistoryE2ETest, ZstarctlPlotLastDrawsTheStrokesJustMadeWithoutWaiting) {
    const std::vector<std::string> live = run_the_strokes();
    ASSERT_EQ(live.size(), expected_);
    const std::string svg = dir_.file("last.svg");
    const std::string log = dir_.file("zstarctl.log");
    test::Process ctl({ZSTARCTL_EXE, "plot", "--socket", socket_, "--last", "3", "--out", svg},
                      log);
    const auto code = ctl.wait(15s);
    ASSERT_TRUE(code.has_value()) << "zstarctl is still waiting:\n" << test::slurp(log);
    EXPECT_EQ(*code, 0) << test::slurp(log);
    EXPECT_NE(test::slurp(log).find("wrote " + svg + " (3 strokes)"), std::string::npos)
        << test::slurp(log);
    const std::string text = slurp_file(svg);
    std::size_t polylines = 0;
    for (auto at = text.find("<polyline class=\"stroke\""); at != std::string::npos;
         at = text.find("<polyline class=\"stroke\"", at + 1)) {
        ++polylines;
    }
    EXPECT_EQ(polylines, 3U);
    for (std::size_t i = live.size() - 3; i < live.size(); ++i) {
        const auto n = json::parse(live[i])["stroke"].get<std::uint32_t>();
        EXPECT_NE(text.find("data-stroke=\"" + std::to_string(n) + "\""), std::string::npos)
            << "stroke " << n;
    }
}

}  // namespace
}  // namespace zstar
