// Zero-velocity compensation on a constant bias: an acceleration offset held through the whole
// window integrates to b T^2 / 2 without the correction, and to nothing with it (both methods).
#include <cmath>

#include <gtest/gtest.h>

#include "zstar/core/stroke_solver.hpp"

namespace zstar::core::zvc_test {
namespace {

constexpr double kDt = 1.0 / 120.0;

struct Record {
    std::vector<BufferedSample> samples;
    StrokeInput input;
};

/// Level rest, then `n` pressed samples reading a constant horizontal bias `bias_g`, then rest.
Record biased_stroke(double bias_g, std::size_t n) {
    Record r;
    const std::size_t pre = 120;
    const std::size_t post = 120;
    for (std::size_t k = 0; k < pre + n + post; ++k) {
        BufferedSample s;
        s.t_s = static_cast<double>(k) * kDt;
        const bool inside = k >= pre && k < pre + n;
        s.accel_g = Eigen::Vector3d(inside ? bias_g : 0.0, 0, 1);
        s.causal_g = s.accel_g;
        s.pressed = inside;
        r.samples.push_back(s);
    }
    r.input.samples = r.samples;
    r.input.press = pre;
    r.input.release = pre + n;
    r.input.dt_s = kDt;
    r.input.want_path = false;
    return r;
}

TEST(ZeroVelocityCompensationTest, RemovesAConstantBiasInTheThesisMethod) {
    const double bias = 0.01;  // 0.63 counts: below the refinement threshold, like a real offset
    const Record r = biased_stroke(bias, 60);
    SolverScratch scratch;
    const StrokeResult result = solve_thesis(r.input, ThesisMethodConfig{}, scratch);
    const double window = 60 * kDt;
    const double uncorrected = 0.5 * bias * kGravityMps2 * window * window;  // about 12 mm
    EXPECT_GT(uncorrected, 0.01);
    EXPECT_LT(std::abs(result.displacement_m.x()), 0.02 * uncorrected)
        << result.displacement_m.transpose();
    EXPECT_LT(std::abs(result.displacement_m.y()), 1e-9);
}

TEST(ZeroVelocityCompensationTest, RemovesAConstantBiasInTheDefaultMethod) {
    const double bias = 0.01;
    const Record r = biased_stroke(bias, 60);
    SolverScratch scratch;
    const StrokeResult result = solve_default(r.input, DefaultMethodConfig{}, scratch);
    const double window = result.t_end - result.t_start;
    const double uncorrected = 0.5 * bias * kGravityMps2 * window * window;
    EXPECT_LT(std::abs(result.displacement_m.x()), 0.05 * uncorrected)
        << result.displacement_m.transpose();
    EXPECT_TRUE(result.displacement_m.allFinite());
}

}  // namespace
}  // namespace zstar::core::zvc_test
