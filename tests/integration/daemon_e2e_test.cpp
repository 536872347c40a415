// The daemon end to end, in process: Service on the fake receiver over a real pty, real
// Unix-socket clients. Strokes must match the offline pipeline on the same bytes exactly.
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/fake/stick_emulator.hpp"
#include "zstar/proto/codec.hpp"

#include "in_process_daemon.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

using test::offline_strokes;
using test::simulated_burst;

class DaemonE2ETest : public test::InProcessDaemonTest {};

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
        // 1.7: the horizontal covariance beside the uncertainty, its along-track part
        ASSERT_TRUE(j.contains("covariance") && j["covariance"].size() == 3U) << *line;
        EXPECT_GT(j["covariance"][0].get<double>() + j["covariance"][2].get<double>(),
                  j["uncertainty"].get<double>() * j["uncertainty"].get<double>());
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

/// Reads a watching client's stream, checking DEVICE events against `?DEVICES;`: after every
/// DEVICE event it asks `?DEVICES;`, and each DEVICES reply must equal the last DEVICE event
/// that came before it in the stream (the reply is made at one moment, and every state change
/// before that moment must already have been sent, with the same content).
class DeviceTracker {
public:
    explicit DeviceTracker(test::SocketClient& client)
        : client_(client) {}

    /// Reads until a DEVICE event with `state` arrives (or `timeout` passes).
    bool wait_state(const std::string& state, std::chrono::milliseconds timeout) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (std::chrono::steady_clock::now() < deadline) {
            auto line = client_.read_line(100ms);
            if (!line) {
                if (client_.closed_by_peer()) {
                    return false;
                }
                continue;
            }
            if (handle(*line) && events_.back()["state"] == state) {
                return true;
            }
        }
        return false;
    }
    /// Asks `?DEVICES;` and reads until its reply (checked like every other) has come.
    bool sync(std::chrono::milliseconds timeout = 3s) {
        const std::size_t before = replies_;
        client_.send("?DEVICES;");
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (replies_ <= before && std::chrono::steady_clock::now() < deadline) {
            if (auto line = client_.read_line(100ms)) {
                handle(*line);
            }
        }
        return replies_ > before;
    }
    /// Sends a request and returns the first line of class `cls` (DEVICE lines on the way are
    /// handled as usual).
    std::optional<json> ask(const std::string& request, const std::string& cls) {
        client_.send(request);
        const auto deadline = std::chrono::steady_clock::now() + 3s;
        while (std::chrono::steady_clock::now() < deadline) {
            auto line = client_.read_line(100ms);
            if (!line) {
                continue;
            }
            if (test::json_class(*line) == cls) {
                return json::parse(*line);
            }
            handle(*line);
        }
        return std::nullopt;
    }

    [[nodiscard]] std::vector<std::string> states() const {
        std::vector<std::string> out;
        for (const auto& e : events_) {
            out.push_back(e["state"].get<std::string>());
        }
        return out;
    }
    [[nodiscard]] const std::vector<json>& events() const { return events_; }
    [[nodiscard]] std::size_t replies() const { return replies_; }
    [[nodiscard]] const json& last_reply() const { return last_reply_; }

private:
    /// True for a DEVICE event.
    bool handle(const std::string& line) {
        const std::string cls = test::json_class(line);
        if (cls == "DEVICE") {
            events_.push_back(json::parse(line));
            client_.send("?DEVICES;");
            return true;
        }
        if (cls == "DEVICES") {
            const json reply = json::parse(line);
            EXPECT_EQ(reply["devices"].size(), 1U) << line;
            last_reply_ = reply["devices"][0];
            if (!events_.empty()) {
                EXPECT_EQ(last_reply_, events_.back())
                    << "?DEVICES disagrees with the last DEVICE event before it";
            }
            ++replies_;
        }
        return false;
    }

    test::SocketClient& client_;
    std::vector<json> events_;
    json last_reply_;
    std::size_t replies_ = 0;
};

/// True when `want` appears in `got` in order (other elements may come between).
bool in_order(const std::vector<std::string>& got, const std::vector<std::string>& want) {
    std::size_t i = 0;
    for (const auto& g : got) {
        if (i < want.size() && g == want[i]) {
            ++i;
        }
    }
    return i == want.size();
}

std::string joined(const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) {
        s += (s.empty() ? "" : " ") + x;
    }
    return s;
}

TEST_F(DaemonE2ETest, DeviceEventsAgreeWithDevicesThroughEveryState) {
    options_.receiver.protocol.burst_start_timeout = 300ms;  // the refusing stick polls sooner
    start_daemon();
    auto client = watcher();
    DeviceTracker t(*client);
    ASSERT_TRUE(t.sync());
    EXPECT_EQ(t.last_reply()["state"], "absent");
    EXPECT_FALSE(t.last_reply()["activated"].get<bool>());

    // A stick that bursts: opening, handshaking, configuring, streaming.
    start_stick(fake::PtyStickOptions{}, fake::constant_source());
    ASSERT_TRUE(t.wait_state("streaming", 10s)) << joined(t.states());
    // The radio goes silent (the stick still answers): stale, then streaming again.
    fake::Faults silent;
    silent.lost_frames = 1.0;
    stick_->set_faults(silent);
    ASSERT_TRUE(t.wait_state("stale", 5s)) << joined(t.states());
    ASSERT_TRUE(t.sync());
    stick_->set_faults(fake::Faults{});
    ASSERT_TRUE(t.wait_state("streaming", 5s)) << joined(t.states());
    stick_->unplug();
    ASSERT_TRUE(t.wait_state("absent", 5s)) << joined(t.states());
    ASSERT_TRUE(t.sync());

    // A stick that never bursts: the daemon polls it.
    fake::PtyStickOptions refusing;
    refusing.stick.bursts = false;
    start_stick(refusing, fake::constant_source());
    ASSERT_TRUE(t.wait_state("polling", 15s)) << joined(t.states());
    // Polled readings are counted in STATUS like burst frames.
    std::optional<json> status;
    ASSERT_TRUE(test::wait_until(
        [&] {
            status = t.ask("?STATUS;", "STATUS");
            if (status && (*status)["samples"].get<std::uint64_t>() > 0) {
                return true;
            }
            std::this_thread::sleep_for(200ms);
            return false;
        },
        10s))
        << (status ? status->dump() : "no STATUS");
    EXPECT_GT((*status)["frames"].get<std::uint64_t>(), 0U) << status->dump();
    stick_->unplug();
    ASSERT_TRUE(t.wait_state("absent", 5s)) << joined(t.states());
    ASSERT_TRUE(t.sync());

    const auto states = t.states();
    std::printf(
        "DEVICE states: %s (%zu checked against ?DEVICES)\n", joined(states).c_str(), t.replies());
    EXPECT_TRUE(in_order(states,
                         {"opening",
                          "handshaking",
                          "configuring",
                          "streaming",
                          "stale",
                          "streaming",
                          "absent",
                          "opening",
                          "handshaking",
                          "configuring",
                          "polling",
                          "absent"}))
        << joined(states);
    for (std::size_t i = 0; i < t.events().size(); ++i) {
        const json& e = t.events()[i];
        const std::string state = e["state"].get<std::string>();
        const bool active = state == "streaming" || state == "polling" || state == "stale";
        EXPECT_EQ(e["activated"].get<bool>(), active) << e.dump();
        EXPECT_EQ(e["sensors"], active ? json::array({0}) : json::array()) << e.dump();
        EXPECT_EQ(e["path"], link_) << e.dump();
        if (i > 0) {
            EXPECT_NE(e, t.events()[i - 1]) << "two DEVICE events without a change: " << e.dump();
        }
    }
    EXPECT_GE(t.replies(), t.events().size());
}

TEST_F(DaemonE2ETest, PollingModeCountsItsReadingsInStatus) {
    options_.receiver.protocol.burst_start_timeout = 300ms;
    fake::PtyStickOptions refusing;
    refusing.stick.bursts = false;  // the daemon falls back to polling with N/v
    start_stick(refusing, fake::constant_source());
    start_daemon();
    auto client = watcher();
    DeviceTracker t(*client);
    ASSERT_TRUE(test::wait_until(
        [&] {
            const auto devices = t.ask("?DEVICES;", "DEVICES");
            if (devices && (*devices)["devices"][0]["state"] == "polling") {
                return true;
            }
            std::this_thread::sleep_for(200ms);
            return false;
        },
        15s));
    std::optional<json> status;
    ASSERT_TRUE(test::wait_until(
        [&] {
            status = t.ask("?STATUS;", "STATUS");
            if (status && (*status)["samples"].get<std::uint64_t>() >= 10) {
                return true;
            }
            std::this_thread::sleep_for(200ms);
            return false;
        },
        10s))
        << (status ? status->dump() : "no STATUS");
    EXPECT_GE((*status)["frames"].get<std::uint64_t>(), 10U) << status->dump();
}

/// `bytes` without the radio periods [first, first + count) (split before each '['): the
/// frames a radio silence of `count` periods loses; the stick's clock runs on.
std::vector<std::uint8_t> without_periods(const std::vector<std::uint8_t>& bytes,
                                          std::size_t first,
                                          std::size_t count) {
    const auto chunks = fake::split_before_frames(bytes);
    std::vector<std::uint8_t> out;
    for (std::size_t i = 0; i < chunks.size(); ++i) {
        if (i < first || i >= first + count) {
            out.insert(out.end(), chunks[i].begin(), chunks[i].end());
        }
    }
    return out;
}

TEST_F(DaemonE2ETest, ALongDropoutIsReportedAndStrokeNumbersStayUnique) {
    // 3 s of radio lost in the middle of 40 s of strokes (360 samples: too many to fill in).
    const auto bytes = without_periods(simulated_burst(40, 5), 600, 90);
    const auto expected = offline_strokes(bytes);
    ASSERT_GE(expected.size(), 8U);
    fake::PtyStickOptions o;
    o.pacing = fake::Pacing::Fast;
    o.burst_bytes = bytes;
    start_daemon();
    auto client = watcher();
    start_stick(o, fake::constant_source());
    std::vector<json> gaps;
    std::vector<std::uint32_t> strokes;
    while (strokes.size() < expected.size()) {
        auto line = client->read_line(10s);
        ASSERT_TRUE(line.has_value()) << "after " << strokes.size() << " strokes";
        const std::string cls = test::json_class(*line);
        if (cls == "GAP") {
            gaps.push_back(json::parse(*line));
        } else if (cls == "STROKE") {
            strokes.push_back(json::parse(*line)["stroke"].get<std::uint32_t>());
        }
    }
    ASSERT_EQ(gaps.size(), 1U) << "the dropout was not reported";
    EXPECT_EQ(gaps[0]["samples"], 360);
    EXPECT_EQ(gaps[0]["filled"], false) << gaps[0].dump();
    for (std::size_t i = 1; i < strokes.size(); ++i) {
        EXPECT_GT(strokes[i], strokes[i - 1]) << "stroke numbers repeat after the dropout";
    }
    // What STATUS counts as lost is exactly what the clients were told about.
    client->send("?STATUS;");
    auto status = client->read_class("STATUS", 2s);
    ASSERT_TRUE(status.has_value());
    EXPECT_EQ(json::parse(*status)["lost_samples"], gaps[0]["samples"]);
}

TEST_F(DaemonE2ETest, StrokeNumbersContinueAcrossAReplug) {
    const auto bytes = simulated_burst(20, 5);
    const auto expected = offline_strokes(bytes);
    ASSERT_GE(expected.size(), 3U);
    fake::PtyStickOptions o;
    o.pacing = fake::Pacing::Fast;
    o.burst_bytes = bytes;
    start_daemon();
    auto client = watcher();
    std::vector<std::uint32_t> strokes;
    for (int plug = 0; plug < 2; ++plug) {
        start_stick(o, fake::constant_source());  // the same strokes again, on a new connection
        for (std::size_t n = 0; n < expected.size(); ++n) {
            auto line = client->read_class("STROKE", 10s);
            ASSERT_TRUE(line.has_value()) << "plug " << plug << ", after " << n << " strokes";
            strokes.push_back(json::parse(*line)["stroke"].get<std::uint32_t>());
        }
        stick_->unplug();
    }
    for (std::size_t i = 1; i < strokes.size(); ++i) {
        EXPECT_GT(strokes[i], strokes[i - 1]) << "stroke numbers repeat after the replug";
    }
}

}  // namespace
}  // namespace zstar
