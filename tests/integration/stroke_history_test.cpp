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
#include <spdlog/sinks/null_sink.h>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/fake/stick_emulator.hpp"
#include "zstar/proto/codec.hpp"

#include "adapters.hpp"
#include "process.hpp"
#include "service.hpp"
#include "socket_client.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

std::shared_ptr<spdlog::logger> quiet(const std::string& name) {
    return std::make_shared<spdlog::logger>(name, std::make_shared<spdlog::sinks::null_sink_mt>());
}

/// Burst bytes of `seconds` of simulated strokes, as the stick sends them.
std::vector<std::uint8_t> simulated_burst(double seconds, std::uint64_t seed) {
    sim::SimConfig sc;
    sc.seed = seed;
    fake::StickEmulator stick(fake::StickConfig{}, fake::simulated_source(sc));
    static_cast<void>(stick.on_host_bytes(std::vector<std::uint8_t>{'R', 'X', 0x00, 0x01}));
    std::vector<std::uint8_t> out;
    for (int i = 0; i < static_cast<int>(seconds * 30); ++i) {
        const auto period = stick.next_period();
        out.insert(out.end(), period->begin(), period->end());
    }
    return out;
}

/// How many strokes the offline pipeline finds in the same bytes.
std::size_t offline_stroke_count(const std::vector<std::uint8_t>& bytes) {
    struct Count final : core::EventSink {
        std::size_t strokes = 0;
        void on_event(const core::Event& e) override {
            strokes += std::holds_alternative<core::StrokeEnded>(e) ? 1U : 0U;
        }
    } count;
    core::Pipeline pipeline{core::PipelineConfig{}};
    daemon::PipelineFeeder feed(pipeline, count);
    driver::CaptureDecoder decoder(driver::ReceiverConfig{});
    decoder.assume_streaming();
    decoder.on_device_bytes(bytes, feed);
    return count.strokes;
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

class StrokeHistoryE2ETest : public ::testing::Test {
protected:
    void SetUp() override {
        if (::access("/dev/ptmx", R_OK | W_OK) != 0) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
        socket_ = dir_.file("zstard.sock");
        options_.device = dir_.file("zstar3");
        options_.clients.socket_path = socket_;
        options_.receiver.backoff_max = 500ms;
        bytes_ = simulated_burst(40, 5);
        expected_ = offline_stroke_count(bytes_);
        ASSERT_GE(expected_, 10U);
    }
    void TearDown() override {
        if (thread_.joinable()) {
            boost::asio::post(io_, [this] {
                service_->stop();
                io_.stop();
            });
            thread_.join();
        }
        service_.reset();
        if (stick_) {
            stick_->stop();
        }
    }

    /// Starts the daemon and the stick (the burst at full speed, then no strokes at all), and
    /// returns every STROKE line a watcher got, as sent: the daemon has made them all.
    std::vector<std::string> run_the_strokes() {
        service_ = std::make_unique<daemon::Service>(
            io_,
            options_,
            notifier_,
            daemon::ServiceLoggers{
                quiet("daemon"), quiet("driver"), quiet("clients"), quiet("igtl")});
        service_->start();
        thread_ = std::thread([this] {
            auto guard = boost::asio::make_work_guard(io_);
            io_.run();
        });
        auto watcher = client();
        watcher->send(R"(?WATCH={"enable":true,"positions":false};)");
        EXPECT_TRUE(watcher->read_class("WATCH", 2s).has_value());
        fake::PtyStickOptions o;
        o.pacing = fake::Pacing::Fast;
        o.burst_bytes = bytes_;
        o.link = options_.device;
        stick_ = std::make_unique<fake::PtyStick>(o, fake::constant_source());
        stick_->start();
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

    /// A connected client past its VERSION banner.
    std::unique_ptr<test::SocketClient> client(int receive_buffer = 0) {
        auto c = std::make_unique<test::SocketClient>(socket_, receive_buffer);
        EXPECT_TRUE(c->connected()) << c->error().message();
        EXPECT_TRUE(c->read_class("VERSION", 2s).has_value());
        return c;
    }

    test::TempDir dir_;
    std::string socket_;
    daemon::ServiceOptions options_;
    std::vector<std::uint8_t> bytes_;
    std::size_t expected_ = 0;
    boost::asio::io_context io_;
    daemon::Notifier notifier_;
    std::unique_ptr<fake::PtyStick> stick_;
    std::unique_ptr<daemon::Service> service_;
    std::thread thread_;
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
