// The daemon end to end, in process: Service on the fake receiver over a real pty, real
// Unix-socket clients. Strokes must match the offline pipeline on the same bytes exactly.
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/fake/stick_emulator.hpp"
#include "zstar/proto/codec.hpp"

#include "adapters.hpp"
#include "service.hpp"
#include "socket_client.hpp"
#include "test_util.hpp"

#include <nlohmann/json.hpp>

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

/// STROKE lines the offline pipeline prints for the same bytes (zstar-replay's path).
std::vector<json> offline_strokes(const std::vector<std::uint8_t>& bytes) {
    struct Collect final : core::EventSink {
        std::vector<json> strokes;
        void on_event(const core::Event& e) override {
            if (std::holds_alternative<core::StrokeEnded>(e)) {
                strokes.push_back(
                    json::parse(proto::encode(*daemon::to_proto(e, daemon::EventSelection{}))));
            }
        }
    } collect;
    core::Pipeline pipeline{core::PipelineConfig{}};
    daemon::PipelineFeeder feed(pipeline, collect);
    driver::CaptureDecoder decoder(driver::ReceiverConfig{});
    decoder.assume_streaming();
    decoder.on_device_bytes(bytes, feed);
    return collect.strokes;
}

class DaemonE2ETest : public ::testing::Test {
protected:
    void SetUp() override {
        if (::access("/dev/ptmx", R_OK | W_OK) != 0) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
        socket_ = dir_.file("zstard.sock");
        link_ = dir_.file("zstar3");
        options_.device = link_;
        options_.clients.socket_path = socket_;
        options_.receiver.backoff_max = 500ms;
    }
    void TearDown() override { stop(); }

    void start_stick(fake::PtyStickOptions o, fake::SampleSource source) {
        o.link = link_;
        stick_ = std::make_unique<fake::PtyStick>(o, std::move(source));
        stick_->start();
    }
    void start_daemon() {
        service_ = std::make_unique<daemon::Service>(
            io_,
            options_,
            notifier_,
            daemon::ServiceLoggers{quiet("daemon"), quiet("driver"), quiet("clients"), quiet("igtl")});
        service_->start();
        thread_ = std::thread([this] {
            auto guard = boost::asio::make_work_guard(io_);
            io_.run();
        });
    }
    void stop() {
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
    std::unique_ptr<test::SocketClient> watcher(const std::string& watch = R"({"enable":true})") {
        auto c = std::make_unique<test::SocketClient>(socket_);
        EXPECT_TRUE(c->connected()) << c->error().message();
        auto banner = c->read_line(2s);
        EXPECT_TRUE(banner.has_value());
        if (banner) {
            EXPECT_EQ(test::json_class(*banner), "VERSION");
        }
        c->send("?WATCH=" + watch + ";");
        EXPECT_TRUE(c->read_class("WATCH", 2s).has_value());
        return c;
    }

    test::TempDir dir_;
    std::string socket_;
    std::string link_;
    daemon::ServiceOptions options_;
    boost::asio::io_context io_;
    daemon::Notifier notifier_;
    std::unique_ptr<fake::PtyStick> stick_;
    std::unique_ptr<daemon::Service> service_;
    std::thread thread_;
};

TEST_F(DaemonE2ETest, StrokesMatchTheOfflinePipelineExactly) {
    const auto bytes = simulated_burst(40, 5);
    const auto expected = offline_strokes(bytes);
    ASSERT_GE(expected.size(), 10U);
    fake::PtyStickOptions o;
    o.pacing = fake::Pacing::Fast;
    o.burst_bytes = bytes;
    start_daemon();
    auto client = watcher();  // connected before the stick streams: nothing is missed
    start_stick(o, fake::constant_source());
    std::vector<json> got;
    while (got.size() < expected.size()) {
        auto line = client->read_class("STROKE", 10s);
        ASSERT_TRUE(line.has_value()) << "after " << got.size() << " strokes";
        auto j = json::parse(*line);
        EXPECT_TRUE(j.contains("time"));
        j.erase("time");
        got.push_back(j);
    }
    // The live daemon, reading the pty in whatever chunks arrive, computes exactly what the
    // offline replay computes: results depend only on the bytes.
    for (std::size_t i = 0; i < expected.size(); ++i) {
        EXPECT_EQ(got[i], expected[i]) << "stroke " << i + 1;
    }
}

TEST_F(DaemonE2ETest, StartsWithoutADeviceAndPicksItUpWhenItAppears) {
    start_daemon();
    auto client = watcher();
    client->send("?DEVICES;");
    auto devices = client->read_class("DEVICES", 2s);
    ASSERT_TRUE(devices.has_value());
    const auto d = json::parse(*devices)["devices"][0];
    EXPECT_FALSE(d["activated"].get<bool>());
    EXPECT_EQ(d["state"], "absent");
    start_stick(fake::PtyStickOptions{}, fake::constant_source());
    bool activated = false;
    while (!activated) {
        auto line = client->read_class("DEVICE", 3s);
        ASSERT_TRUE(line.has_value()) << "no DEVICE event after the receiver appeared";
        activated = json::parse(*line)["activated"].get<bool>();
    }
}

TEST_F(DaemonE2ETest, KeepsClientsAcrossUnplugAndReplugAndTellsThem) {
    start_stick(fake::PtyStickOptions{}, fake::constant_source());
    start_daemon();
    auto client = watcher();
    auto wait_device = [&](bool activated) {
        while (true) {
            auto line = client->read_class("DEVICE", 5s);
            if (!line) {
                return false;
            }
            if (json::parse(*line)["activated"].get<bool>() == activated) {
                return true;
            }
        }
    };
    ASSERT_TRUE(wait_device(true));
    for (int cycle = 0; cycle < 3; ++cycle) {
        stick_->unplug();
        ASSERT_TRUE(wait_device(false)) << "cycle " << cycle;
        stick_->replug();
        ASSERT_TRUE(wait_device(true)) << "cycle " << cycle;
    }
    EXPECT_FALSE(client->closed_by_peer());
    client->send("?STATUS;");
    auto status = client->read_class("STATUS", 2s);
    ASSERT_TRUE(status.has_value());
    EXPECT_EQ(json::parse(*status)["reconnects"], 3);
}

TEST_F(DaemonE2ETest, ManyClientsGetEveryStrokeWhileOneNeverReads) {
    const auto bytes = simulated_burst(30, 9);
    const auto expected = offline_strokes(bytes);
    fake::PtyStickOptions o;
    o.pacing = fake::Pacing::Fast;
    o.burst_bytes = bytes;
    start_daemon();
    std::vector<std::unique_ptr<test::SocketClient>> clients;
    for (int i = 0; i < 40; ++i) {
        clients.push_back(watcher(R"({"enable":true,"samples":true})"));
    }
    auto stalled = std::make_unique<test::SocketClient>(socket_, 4096);
    stalled->send(R"(?WATCH={"enable":true,"samples":true,"positions":true};)");  // and never reads
    start_stick(o, fake::constant_source());
    for (auto& c : clients) {
        std::size_t strokes = 0;
        while (strokes < expected.size()) {
            ASSERT_TRUE(c->read_class("STROKE", 10s).has_value()) << strokes << " strokes";
            ++strokes;
        }
    }
}

}  // namespace
}  // namespace zstar
