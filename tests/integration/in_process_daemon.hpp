// What the in-process end-to-end suites share: the daemon's Service on its own loop thread, a
// fake receiver on a real pty behind a link, real Unix-socket clients, and the offline pipeline
// the live strokes are compared with.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <unistd.h>

#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/post.hpp>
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
#include "service.hpp"
#include "socket_client.hpp"
#include "test_util.hpp"

namespace zstar::test {

/// The four loggers of a Service, all discarding (the suites check behaviour, not log lines).
inline daemon::ServiceLoggers quiet_loggers() {
    const auto quiet = [](const char* name) {
        return std::make_shared<spdlog::logger>(name,
                                                std::make_shared<spdlog::sinks::null_sink_mt>());
    };
    return daemon::ServiceLoggers{
        quiet("daemon"), quiet("driver"), quiet("clients"), quiet("igtl")};
}

/// Burst bytes of `seconds` of simulated strokes, as the stick sends them.
inline std::vector<std::uint8_t> simulated_burst(double seconds, std::uint64_t seed) {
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

/// Burst bytes of a stick with `config` (in the default dialect) playing a finite `source` to
/// its end, as the stick sends them once every connected sensor bursts.
inline std::vector<std::uint8_t> source_burst(const fake::StickConfig& config,
                                              fake::SampleSource source) {
    fake::StickEmulator stick(config, std::move(source));
    const auto mask = static_cast<std::uint16_t>((1U << config.sensors) - 1U);
    static_cast<void>(stick.on_host_bytes(std::vector<std::uint8_t>{
        'R', 'X', static_cast<std::uint8_t>(mask >> 8U), static_cast<std::uint8_t>(mask & 0xFFU)}));
    std::vector<std::uint8_t> out;
    while (auto period = stick.next_period()) {
        out.insert(out.end(), period->begin(), period->end());
    }
    return out;
}

/// The STROKE lines the offline pipeline prints for the same bytes (zstar-replay's path).
inline std::vector<nlohmann::json> offline_strokes(const std::vector<std::uint8_t>& bytes) {
    struct Collect final : core::EventSink {
        std::vector<nlohmann::json> strokes;
        void on_event(const core::Event& e) override {
            if (const auto* ended = std::get_if<core::StrokeEnded>(&e)) {
                strokes.push_back(nlohmann::json::parse(proto::encode(daemon::to_proto(*ended))));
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

/// A fixture with the daemon in this process: `options_` to adjust in SetUp, then
/// start_daemon() and start_stick() in either order; TearDown stops both.
class InProcessDaemonTest : public ::testing::Test {
protected:
    void SetUp() override {
        if (::access("/dev/ptmx", R_OK | W_OK) != 0) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
        socket_ = dir_.file("zstard.sock");
        link_ = dir_.file("zstar3");
        options_.device = link_;
        options_.clients.socket_path = socket_;
        options_.receiver.backoff_max = std::chrono::milliseconds(500);
    }
    void TearDown() override { stop(); }

    void start_stick(fake::PtyStickOptions o, fake::SampleSource source) {
        o.link = link_;
        stick_ = std::make_unique<fake::PtyStick>(o, std::move(source));
        stick_->start();
    }
    void start_daemon() {
        service_ = std::make_unique<daemon::Service>(io_, options_, notifier_, quiet_loggers());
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
    /// A connected client past its VERSION banner.
    std::unique_ptr<SocketClient> client(int receive_buffer = 0) {
        auto c = std::make_unique<SocketClient>(socket_, receive_buffer);
        EXPECT_TRUE(c->connected()) << c->error().message();
        EXPECT_TRUE(c->read_class("VERSION", std::chrono::seconds(2)).has_value());
        return c;
    }
    /// A client that sent `?WATCH=watch;` and got the WATCH reply.
    std::unique_ptr<SocketClient> watcher(const std::string& watch = R"({"enable":true})") {
        auto c = client();
        c->send("?WATCH=" + watch + ";");
        EXPECT_TRUE(c->read_class("WATCH", std::chrono::seconds(2)).has_value());
        return c;
    }

    TempDir dir_;
    std::string socket_;
    std::string link_;
    daemon::ServiceOptions options_;
    boost::asio::io_context io_;
    daemon::Notifier notifier_;
    std::unique_ptr<fake::PtyStick> stick_;
    std::unique_ptr<daemon::Service> service_;
    std::thread thread_;
};

}  // namespace zstar::test
