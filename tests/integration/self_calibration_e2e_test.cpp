// Self-calibration in the daemon: rests in many attitudes from the fake receiver engage a refined
// calibration, zstard keeps it in its own file (never the calibration file), and a restarted
// daemon applies it from its first sample; a corrupt file is ignored.
#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/core/self_calibrator.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/text_file.hpp"

#include "in_process_daemon.hpp"

namespace zstar {
namespace self_calibration_e2e_test {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

/// Counts of a sensor with 5 % scale and 60-80 mg bias errors: 20 attitudes with roll and pitch
/// in +-40 degrees, 2.5 s still each, a short shake between them (no button).
std::vector<fake::SensorSample> rests_in_many_attitudes() {
    const Eigen::Vector3d bias(0.06, -0.05, 0.08);
    const Eigen::Vector3d scale(1.05, 0.95, 1.04);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> tilt(-0.7, 0.7);
    std::vector<fake::SensorSample> out;
    for (int pose = 0; pose < 20; ++pose) {
        const double r = tilt(rng);
        const double p = tilt(rng);
        const Eigen::Vector3d g(-std::sin(p), std::sin(r) * std::cos(p), std::cos(r) * std::cos(p));
        const Eigen::Vector3d raw = bias + scale.cwiseProduct(g);
        fake::SensorSample s;
        for (int i = 0; i < 3; ++i) {
            s.counts[static_cast<std::size_t>(i)] =
                static_cast<std::int16_t>(std::lround(63.0 * raw(i)));
        }
        out.insert(out.end(), 300, s);
        for (int k = 0; k < 12; ++k) {  // moved: 20 counts up and down
            fake::SensorSample shake = s;
            shake.counts[0] = static_cast<std::int16_t>(s.counts[0] + (k % 2 == 0 ? 20 : -20));
            out.push_back(shake);
        }
    }
    return out;
}

class SelfCalibrationE2ETest : public test::InProcessDaemonTest {
protected:
    void SetUp() override {
        InProcessDaemonTest::SetUp();
        if (IsSkipped()) {
            return;
        }
        self_file_ = dir_.file("zstard.self");
        options_.self_calibration_file = self_file_;
    }

    /// Plays the rests through the fake stick and waits until the daemon has read them all.
    void play_rests() {
        const auto samples = rests_in_many_attitudes();
        fake::PtyStickOptions o;
        o.pacing = fake::Pacing::Fast;
        o.burst_bytes = test::source_burst(fake::StickConfig{}, fake::sequence_source(samples));
        start_daemon();
        auto c = client();
        start_stick(o, fake::constant_source());
        std::optional<json> status;
        ASSERT_TRUE(test::wait_until(
            [&] {
                c->send("?STATUS;");
                if (auto line = c->read_class("STATUS", 2s)) {
                    status = json::parse(*line);
                    if ((*status)["samples"].get<std::uint64_t>() >= samples.size()) {
                        return true;
                    }
                }
                std::this_thread::sleep_for(100ms);
                return false;
            },
            30s))
            << (status ? status->dump() : "no STATUS");
        last_status_ = *status;
    }

    std::string self_file_;
    json last_status_;
};

TEST_F(SelfCalibrationE2ETest, ARestartedDaemonAppliesTheSavedSelfCalibration) {
    play_rests();
    // STATUS says so (1.6).
    const json& sc = last_status_["self_calibration"];
    EXPECT_EQ(sc["mode"], "apply");
    EXPECT_EQ(sc["file"], self_file_);
    ASSERT_EQ(sc["sensors"].size(), 1U) << sc.dump();
    EXPECT_EQ(sc["sensors"][0]["state"], "ready") << sc.dump();
    EXPECT_TRUE(sc["sensors"][0]["applied"].get<bool>());
    EXPECT_GE(sc["sensors"][0]["rests"].get<int>(), 12);
    EXPECT_GT(sc["sensors"][0]["spread"].get<double>(), 0.52);
    stop();  // saves at stop
    ASSERT_TRUE(std::filesystem::exists(self_file_));
    const auto records =
        core::parse_self_calibration_text(read_text_file(self_file_, 1 << 20, "self"), self_file_);
    ASSERT_EQ(records.size(), 1U);
    EXPECT_EQ(records[0].sensor, 0U);
    EXPECT_GE(records[0].rests.size(), 12U);
    ASSERT_TRUE(records[0].refined.has_value());
    EXPECT_FALSE(std::filesystem::exists(self_file_ + ".tmp"));

    // A new daemon with the same configuration: applied before its first sample.
    boost::asio::io_context io;
    daemon::Notifier notifier;
    daemon::Service again(io, options_, notifier, test::quiet_loggers());
    again.start();
    const core::SensorCalibration& active = again.pipeline().active_calibration(0);
    EXPECT_FALSE(active.is_identity());
    ASSERT_NE(again.pipeline().self_calibrator(0), nullptr);
    EXPECT_TRUE(again.pipeline().self_calibrator(0)->report().engaged);
    // The same calibration as the first daemon's, within its 0.5 mg refit tolerance.
    for (const auto& r : records[0].rests) {
        EXPECT_LT((active.apply(r.mean_g) - records[0].refined->apply(r.mean_g)).norm(), 0.001);
    }
    ASSERT_NE(again.self_calibration_store(), nullptr);
    EXPECT_EQ(again.self_calibration_store()->error(), "");
    again.stop();
    io.run_for(200ms);
}

TEST_F(SelfCalibrationE2ETest, ACorruptFileIsIgnoredAndReplaced) {
    write_text_file(self_file_, "sensor = 0\nrest = what\n");
    options_.pipeline.self_calibration.mode = core::SelfCalibrationMode::Report;
    play_rests();
    ASSERT_NE(service_->self_calibration_store(), nullptr);
    EXPECT_NE(last_status_["self_calibration"]["file_error"].get<std::string>().find("rest"),
              std::string::npos)
        << last_status_.dump();  // the parse error of the corrupt file, until a save works
    EXPECT_FALSE(last_status_["self_calibration"]["sensors"][0]["applied"].get<bool>());
    stop();
    const auto records =
        core::parse_self_calibration_text(read_text_file(self_file_, 1 << 20, "self"), self_file_);
    ASSERT_EQ(records.size(), 1U);
    EXPECT_GE(records[0].rests.size(), 12U);
    EXPECT_FALSE(records[0].refined.has_value());  // report mode: never applied
}

}  // namespace
}  // namespace self_calibration_e2e_test
}  // namespace zstar
