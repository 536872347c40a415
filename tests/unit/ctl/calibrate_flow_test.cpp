// End to end: zstarctl calibrate against a fake daemon whose synthetic sensor, with a known
// bias and scale, is "placed" in each pose at the moment the client reads the user's Enter.
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <streambuf>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <gtest/gtest.h>

#include "zstar/core/calibration.hpp"
#include "zstar/core/types.hpp"
#include "zstar/text_file.hpp"

#include "commands.hpp"
#include "fake_daemon.hpp"
#include "format.hpp"
#include "test_util.hpp"

namespace zstar::ctl {
namespace {

/// An input stream whose every line is produced on demand: `next(k)` runs when the client
/// reads line k and returns its text (nullopt: end of input).
class LineSource : public std::streambuf {
public:
    explicit LineSource(std::function<std::optional<std::string>(int)> next)
        : next_(std::move(next)) {}

protected:
    int_type underflow() override {
        const std::optional<std::string> line = next_(count_++);
        if (!line) {
            return traits_type::eof();
        }
        line_ = *line + "\n";
        setg(line_.data(), line_.data(), line_.data() + line_.size());
        return traits_type::to_int_type(line_[0]);
    }

private:
    std::function<std::optional<std::string>(int)> next_;
    std::string line_;
    int count_ = 0;
};

/// A sensor with bias, per-axis scale and white noise, reading a settable gravity direction.
class SyntheticSensor {
public:
    SyntheticSensor(Eigen::Vector3d bias_g, Eigen::Vector3d scale, double noise_g)
        : bias_g_(std::move(bias_g))
        , scale_(std::move(scale))
        , noise_(0.0, noise_g) {}

    /// `up`: the body-frame direction pointing up (normalised here).
    void place(const Eigen::Vector3d& up, int moving_samples = 40) {
        const std::lock_guard lock(mutex_);
        up_ = up.normalized();
        moving_ = moving_samples;
    }

    /// The next SAMPLE line (m/s^2).
    std::string sample_line() {
        const std::lock_guard lock(mutex_);
        Eigen::Vector3d g = scale_.cwiseProduct(up_) + bias_g_;
        for (Eigen::Index i = 0; i < 3; ++i) {
            g(i) += noise_(rng_) + (moving_ > 0 ? 100.0 * noise_(rng_) : 0.0);
        }
        if (moving_ > 0) {
            --moving_;
        }
        const Eigen::Vector3d acc = g * core::kGravityMps2;
        const double t = static_cast<double>(n_++) / 120.0;
        return R"({"class":"SAMPLE","sensor":0,"t":)" + fixed(t, 6) + R"(,"acc":[)" +
               fixed(acc(0), 6) + "," + fixed(acc(1), 6) + "," + fixed(acc(2), 6) +
               R"(],"buttons":0,"future_field":{"x":1}})";
    }

private:
    std::mutex mutex_;
    Eigen::Vector3d bias_g_, scale_;
    Eigen::Vector3d up_{0, 0, 1};
    int moving_ = 0;
    std::mt19937 rng_{42};
    std::normal_distribution<double> noise_;
    std::uint64_t n_ = 0;
};

/// STATUS of a daemon without self-calibration (off, or older than protocol 1.6).
constexpr const char* kStatusWithout = R"({"class":"STATUS","frames":10,"samples":40})";
/// STATUS of a daemon whose self-calibration reports only (it never changes SAMPLE).
constexpr const char* kStatusReport =
    R"({"class":"STATUS","frames":10,"samples":40,"self_calibration":{"mode":"report","file":"",)"
    R"("sensors":[{"sensor":0,"state":"ready","applied":false,"rests":14,"rests_needed":12}]}})";
/// STATUS of a daemon whose self-calibration applies, still collecting for sensor 0.
constexpr const char* kStatusApply =
    R"({"class":"STATUS","frames":10,"samples":40,"self_calibration":{"mode":"apply","file":"",)"
    R"("sensors":[{"sensor":0,"state":"collecting","applied":false,"rests":5,"rests_needed":12}]}})";

struct Harness {
    test::TempDir dir;
    std::string socket = dir.file("zstard.sock");
    SyntheticSensor sensor;
    std::string status_line;
    bool watching = false;  // touched by the fake daemon's thread only
    test::FakeDaemon daemon;

    Harness(Eigen::Vector3d bias, Eigen::Vector3d scale, std::string status = kStatusWithout)
        : sensor(std::move(bias), std::move(scale), 0.001)
        , status_line(std::move(status))
        , daemon(
              socket,
              [this](const std::string& request, const test::FakeDaemon::Send& send) {
                  if (request == "?STATUS;") {
                      send(status_line);
                  } else if (request.rfind("?WATCH=", 0) == 0) {
                      watching = true;
                      send(R"({"class":"WATCH","enable":true,"samples":true})");
                  }
              },
              [this](const test::FakeDaemon::Send& send) {
                  if (watching) {
                      send(sensor.sample_line());
                  }
                  return true;
              }) {}
};

CalibrateOptions fast_options(const std::string& out) {
    CalibrateOptions o;
    o.out = out;
    o.seconds = 1.0;  // 120 still samples; the fake streams at 1 kHz
    return o;
}

TEST(CalibrateFlowTest, SixPosesRecoverKnownBiasAndScale) {
    const Eigen::Vector3d bias(0.030, -0.020, 0.050);
    const Eigen::Vector3d scale(1.040, 0.980, 1.010);
    Harness h(bias, scale, kStatusReport);  // report mode: SAMPLE is the configured calibration
    const std::vector<Eigen::Vector3d> ups = {
        {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    LineSource source([&](int k) -> std::optional<std::string> {
        if (k >= static_cast<int>(ups.size())) {
            return std::nullopt;
        }
        h.sensor.place(ups[static_cast<std::size_t>(k)]);  // the user turns the pen, Enter
        return std::string();
    });
    std::istream in(&source);
    std::ostringstream out, err;
    Io io{in, out, err};
    const std::string file = h.dir.file("cal.txt");

    const int rc = run_calibrate(h.socket, fast_options(file), io);

    ASSERT_EQ(rc, 0) << err.str() << out.str();
    EXPECT_NE(out.str().find("Pose 1/6: place the pen with +X up, hold still, press Enter"),
              std::string::npos)
        << out.str();
    EXPECT_NE(out.str().find("Pose 6/6: place the pen with -Z up"), std::string::npos);
    EXPECT_NE(out.str().find("residual"), std::string::npos);
    ASSERT_TRUE(std::filesystem::exists(file));
    const core::SensorCalibration cal =
        core::parse_calibration_text(read_text_file(file, 64 * 1024, "calibration file"), file);
    for (Eigen::Index i = 0; i < 3; ++i) {
        EXPECT_NEAR(cal.bias_g(i), bias(i), 1e-3) << "axis " << i;
        EXPECT_NEAR(cal.matrix(i, i), 1.0 / scale(i), 1e-3) << "axis " << i;
    }
    EXPECT_LT(cal.residual_g, 1e-3);
    // STATUS first (the self-calibration check), then the WATCH of the samples.
    const std::vector<std::string> requests = h.daemon.requests();
    ASSERT_GE(requests.size(), 2U);
    EXPECT_EQ(requests[0], "?STATUS;");
    EXPECT_EQ(requests[1].rfind("?WATCH={", 0), 0U) << requests[1];
    EXPECT_NE(requests[1].find(R"("samples":true)"), std::string::npos);
}

TEST(CalibrateFlowTest, RefusesWhileTheSelfCalibrationApplies) {
    Harness h(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones(), kStatusApply);
    h.sensor.place({1, 0, 0});
    std::istringstream in("\n\n\n\n\n\n");
    std::ostringstream out, err;
    Io io{in, out, err};
    const std::string file = h.dir.file("cal.txt");
    EXPECT_EQ(run_calibrate(h.socket, fast_options(file), io), 1);
    EXPECT_NE(err.str().find("[calibration] self_calibration = apply"), std::string::npos)
        << err.str();
    EXPECT_NE(err.str().find("Set `self_calibration = report` (or `off`) in the [calibration]"),
              std::string::npos)
        << err.str();
    EXPECT_NE(err.str().find("sensor 0 is collecting with 5 rests"), std::string::npos)
        << err.str();
    EXPECT_EQ(out.str().find("Pose 1"), std::string::npos) << out.str();
    EXPECT_FALSE(std::filesystem::exists(file));
    // Nothing was watched: the refusal comes before any sample is asked for.
    EXPECT_EQ(h.daemon.requests(), std::vector<std::string>{"?STATUS;"});
}

TEST(CalibrateFlowTest, EllipsoidTakesExtraPosesUntilDone) {
    const Eigen::Vector3d bias(-0.015, 0.025, 0.010);
    const Eigen::Vector3d scale(0.970, 1.030, 1.020);
    Harness h(bias, scale);
    const std::vector<Eigen::Vector3d> ups = {{1, 0, 0},
                                              {-1, 0, 0},
                                              {0, 1, 0},
                                              {0, -1, 0},
                                              {0, 0, 1},
                                              {0, 0, -1},
                                              {1, 1, 0},
                                              {0, 1, 1},
                                              {1, 0, -1},
                                              {-1, -1, 1}};
    LineSource source([&](int k) -> std::optional<std::string> {
        if (k < static_cast<int>(ups.size())) {
            h.sensor.place(ups[static_cast<std::size_t>(k)]);
            return std::string();
        }
        return k == static_cast<int>(ups.size()) ? std::optional<std::string>("done")
                                                 : std::nullopt;
    });
    std::istream in(&source);
    std::ostringstream out, err;
    Io io{in, out, err};
    const std::string file = h.dir.file("cal.txt");
    CalibrateOptions options = fast_options(file);
    options.ellipsoid = true;

    ASSERT_EQ(run_calibrate(h.socket, options, io), 0) << err.str() << out.str();
    EXPECT_NE(out.str().find("Pose 7: any other orientation"), std::string::npos);
    const core::SensorCalibration cal =
        core::parse_calibration_text(read_text_file(file, 64 * 1024, "calibration file"), file);
    for (Eigen::Index i = 0; i < 3; ++i) {
        EXPECT_NEAR(cal.bias_g(i), bias(i), 2e-3) << "axis " << i;
        EXPECT_NEAR(cal.matrix(i, i), 1.0 / scale(i), 2e-3) << "axis " << i;
    }
}

TEST(CalibrateFlowTest, WrongPoseIsMeasuredAgain) {
    const Eigen::Vector3d bias(0.0, 0.0, 0.0);
    const Eigen::Vector3d scale(1.0, 1.0, 1.0);
    Harness h(bias, scale);
    // The first Enter comes with -Y up instead of +X up; then the six right poses.
    const std::vector<Eigen::Vector3d> ups = {
        {0, -1, 0}, {1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
    LineSource source([&](int k) -> std::optional<std::string> {
        if (k >= static_cast<int>(ups.size())) {
            return std::nullopt;
        }
        h.sensor.place(ups[static_cast<std::size_t>(k)]);
        return std::string();
    });
    std::istream in(&source);
    std::ostringstream out, err;
    Io io{in, out, err};
    ASSERT_EQ(run_calibrate(h.socket, fast_options(h.dir.file("cal.txt")), io), 0) << err.str();
    EXPECT_NE(out.str().find("that looks like -Y up, not +X up"), std::string::npos) << out.str();
}

TEST(CalibrateFlowTest, EndOfInputAbortsWithoutWritingAFile) {
    Harness h(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
    std::istringstream in("\n\n");  // two poses, then the input ends
    h.sensor.place({1, 0, 0});
    std::ostringstream out, err;
    Io io{in, out, err};
    const std::string file = h.dir.file("cal.txt");
    EXPECT_EQ(run_calibrate(h.socket, fast_options(file), io), 1);
    EXPECT_NE(err.str().find("input ended before the calibration was complete"), std::string::npos)
        << err.str();
    EXPECT_FALSE(std::filesystem::exists(file));
}

}  // namespace
}  // namespace zstar::ctl
