// Self-calibration in the daemon: rests in many attitudes from the fake receiver engage a refined
// calibration, zstard keeps it in its own file (never the calibration file), and a restarted
// daemon applies it from its first sample; a corrupt file is ignored. In apply mode it moves the
// SAMPLE readings a guided calibration averages, so `zstarctl calibrate` refuses to run then,
// and runs in report mode.
#include <cmath>
#include <filesystem>
#include <numbers>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/core/self_calibrator.hpp"
#include "zstar/core/types.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/text_file.hpp"

#include "in_process_daemon.hpp"
#include "process.hpp"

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

/// The mean SAMPLE `acc` over [from_s, to_s) of device time since the first sample.
Eigen::Vector3d mean_acc(const std::vector<json>& samples, double from_s, double to_s) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (const json& s : samples) {
        const double t = s["t"].get<double>() - samples.front()["t"].get<double>();
        if (t >= from_s && t < to_s) {
            sum += Eigen::Vector3d(
                s["acc"][0].get<double>(), s["acc"][1].get<double>(), s["acc"][2].get<double>());
            ++n;
        }
    }
    EXPECT_GT(n, 5) << "samples in [" << from_s << ", " << to_s << ")";
    return n > 0 ? Eigen::Vector3d(sum / n) : Eigen::Vector3d::Zero();
}

TEST_F(SelfCalibrationE2ETest, InApplyModeTheSamplesOfARestingPenMoveWhenItEngages) {
    // What `zstarctl calibrate` averages is SAMPLE `acc`: the same raw counts read before and
    // after the self-calibration engages differ by its refinement (tens of mg here). A guided
    // calibration whose poses straddle that moment mixes two calibrations.
    auto samples = rests_in_many_attitudes();
    const std::vector<fake::SensorSample> first(samples.begin(), samples.begin() + 300);
    const double end_s = static_cast<double>(samples.size()) / 120.0;
    samples.insert(samples.end(), first.begin(), first.end());
    fake::PtyStickOptions o;
    o.pacing = fake::Pacing::Fast;
    o.burst_bytes = test::source_burst(fake::StickConfig{}, fake::sequence_source(samples));
    start_daemon();
    auto w = watcher(R"({"enable":true,"samples":true,"sensor":0,"rate":10})");
    start_stick(o, fake::constant_source());
    std::vector<json> lines;
    ASSERT_TRUE(test::wait_until(
        [&] {
            while (const auto line = w->read_class("SAMPLE", 200ms)) {
                lines.push_back(json::parse(*line));
                if (lines.back()["t"].get<double>() - lines.front()["t"].get<double>() >
                    end_s + 2.2) {
                    return true;
                }
            }
            return false;
        },
        30s))
        << lines.size() << " samples";
    auto c = client();
    c->send("?STATUS;");
    const auto status = c->read_class("STATUS", 2s);
    ASSERT_TRUE(status.has_value());
    const json sc = json::parse(*status)["self_calibration"];
    ASSERT_TRUE(sc["sensors"][0]["applied"].get<bool>()) << sc.dump();
    const Eigen::Vector3d before = mean_acc(lines, 0.5, 2.0);
    const Eigen::Vector3d after = mean_acc(lines, end_s + 0.5, end_s + 2.0);
    EXPECT_GT((after - before).norm(), 0.02 * core::kGravityMps2)
        << "before " << before.transpose() << " after " << after.transpose();
    // ... and the refined reading is the one closer to 1 g.
    EXPECT_LT(std::abs(after.norm() - core::kGravityMps2),
              std::abs(before.norm() - core::kGravityMps2));
}

/// zstarctl calibrate as a user runs it: the program, on the test's socket, standard input from
/// `input`; returns its exit code and output.
std::pair<std::optional<int>, std::string> run_zstarctl_calibrate(const test::TempDir& dir,
                                                                  const std::string& socket,
                                                                  const std::string& input) {
    const std::string in_path = dir.file("answers.txt");
    write_text_file(in_path, input);
    const int in_fd = ::open(in_path.c_str(), O_RDONLY | O_CLOEXEC);
    EXPECT_GE(in_fd, 0);
    const std::string log = dir.file("zstarctl.log");
    test::Process ctl({ZSTARCTL_EXE,
                       "calibrate",
                       "--socket",
                       socket,
                       "--seconds",
                       "0.5",
                       "--out",
                       dir.file("calibration.txt")},
                      log,
                      {},
                      in_fd);
    const auto code = ctl.wait(20s);
    ::close(in_fd);
    return {code, test::slurp(log)};
}

TEST_F(SelfCalibrationE2ETest, ZstarctlCalibrateRefusesWhileTheSelfCalibrationApplies) {
    play_rests();  // apply mode (the default): engaged and applied to sensor 0
    ASSERT_TRUE(last_status_["self_calibration"]["sensors"][0]["applied"].get<bool>());
    const auto [code, log] = run_zstarctl_calibrate(dir_, socket_, "\n\n\n\n\n\n");
    ASSERT_TRUE(code.has_value()) << "zstarctl is still running:\n" << log;
    EXPECT_EQ(*code, 1) << log;
    EXPECT_NE(log.find("[calibration] self_calibration = apply"), std::string::npos) << log;
    EXPECT_NE(log.find("it is applied to sensor 0 now"), std::string::npos) << log;
    EXPECT_NE(log.find("Set `self_calibration = report` (or `off`)"), std::string::npos) << log;
    EXPECT_EQ(log.find("Pose 1"), std::string::npos) << log;
    EXPECT_FALSE(std::filesystem::exists(dir_.file("calibration.txt")));
}

TEST_F(SelfCalibrationE2ETest, ZstarctlCalibrateMeasuresInReportMode) {
    // Report mode never changes SAMPLE: the guided calibration runs and measures live samples
    // (the pen lies +Z up, so pose 1, +X up, is measured and asked for again; then the input
    // ends).
    options_.pipeline.self_calibration.mode = core::SelfCalibrationMode::Report;
    start_daemon();
    start_stick(fake::PtyStickOptions{}, fake::constant_source());
    auto c = client();
    ASSERT_TRUE(test::wait_until(
        [&] {
            c->send("?STATUS;");
            const auto line = c->read_class("STATUS", 2s);
            std::this_thread::sleep_for(100ms);
            return line && json::parse(*line)["samples"].get<std::uint64_t>() > 0;
        },
        10s));
    const auto [code, log] = run_zstarctl_calibrate(dir_, socket_, "\n");
    ASSERT_TRUE(code.has_value()) << "zstarctl is still running:\n" << log;
    EXPECT_EQ(*code, 1) << log;
    EXPECT_EQ(log.find("self_calibration"), std::string::npos) << log;
    EXPECT_NE(log.find("Pose 1/6: place the pen with +X up"), std::string::npos) << log;
    EXPECT_NE(log.find("that looks like +Z up, not +X up"), std::string::npos) << log;
    EXPECT_NE(log.find("input ended before the calibration was complete"), std::string::npos)
        << log;
}

}  // namespace
}  // namespace self_calibration_e2e_test
}  // namespace zstar
