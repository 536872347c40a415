// Integrators: closed forms for constant, ramp and sine inputs; frequency responses against the
// thesis formulas; the recursion's steady state against integrator_response.
#include "zstar/core/integrator.hpp"

#include <array>
#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <vector>

#include <Eigen/Dense>
#include <gtest/gtest.h>

namespace zstar::core::integrator_test {
namespace {

constexpr double kFs = 120.0;
constexpr double kDt = 1.0 / kFs;
constexpr double kPi = std::numbers::pi;

constexpr std::array<IntegratorKind, 4> kAllKinds = {
    IntegratorKind::RunningSum,
    IntegratorKind::Trapezoid,
    IntegratorKind::Simpson13,
    IntegratorKind::Simpson38,
};

std::vector<Eigen::Vector3d> run(IntegratorKind kind, const std::vector<Eigen::Vector3d>& x) {
    std::vector<Eigen::Vector3d> y(x.size());
    integrate(kind, x, y, kDt);
    return y;
}

TEST(IntegratorTest, ConstantInput) {
    const std::vector<Eigen::Vector3d> x(50, Eigen::Vector3d(1.0, -2.0, 0.5));
    const auto expect = [&](IntegratorKind kind, auto offset) {
        const std::vector<Eigen::Vector3d> y = run(kind, x);
        for (std::size_t k = 0; k < y.size(); ++k) {
            const double s = kDt * (static_cast<double>(k) + offset(k));
            EXPECT_LT((y[k] - s * x[0]).norm(), 1e-13)
                << "kind " << static_cast<int>(kind) << " k " << k;
        }
    };
    // Zero before the record: each rule's start-up leaves a constant (or periodic) offset.
    expect(IntegratorKind::RunningSum, [](std::size_t) { return 1.0; });
    expect(IntegratorKind::Trapezoid, [](std::size_t) { return 0.5; });
    expect(IntegratorKind::Simpson13, [](std::size_t k) { return k % 2 == 0 ? 1.0 / 3 : 2.0 / 3; });
    expect(IntegratorKind::Simpson38,
           [](std::size_t k) { return (3.0 + static_cast<double>(k % 3)) / 8; });
}

TEST(IntegratorTest, SimpsonMatchesReferenceStartUp) {
    // ref_pipeline.simpson: y[0] = dt/3 x0, y[1] = dt/3 (x1 + 4 x0), then the recursion.
    std::vector<Eigen::Vector3d> x = {Eigen::Vector3d(3, 0, 0),
                                      Eigen::Vector3d(5, 0, 0),
                                      Eigen::Vector3d(7, 0, 0),
                                      Eigen::Vector3d(-1, 0, 0)};
    const std::vector<Eigen::Vector3d> y = run(IntegratorKind::Simpson13, x);
    EXPECT_DOUBLE_EQ(y[0].x(), kDt / 3 * 3);
    EXPECT_DOUBLE_EQ(y[1].x(), kDt / 3 * (5 + 4 * 3));
    EXPECT_DOUBLE_EQ(y[2].x(), y[0].x() + kDt / 3 * (7 + 4 * 5 + 3));
    EXPECT_DOUBLE_EQ(y[3].x(), y[1].x() + kDt / 3 * (-1 + 4 * 7 + 5));
}

TEST(IntegratorTest, RampInput) {
    std::vector<Eigen::Vector3d> x(60);
    for (std::size_t k = 0; k < x.size(); ++k) {
        x[k] = Eigen::Vector3d(static_cast<double>(k) * kDt, 0, 0);  // x = t, integral t^2 / 2
    }
    const std::vector<Eigen::Vector3d> rs = run(IntegratorKind::RunningSum, x);
    const std::vector<Eigen::Vector3d> tr = run(IntegratorKind::Trapezoid, x);
    const std::vector<Eigen::Vector3d> s13 = run(IntegratorKind::Simpson13, x);
    for (std::size_t k = 0; k < x.size(); ++k) {
        const double t = static_cast<double>(k) * kDt;
        EXPECT_NEAR(rs[k].x(), t * t / 2 + t * kDt / 2, 1e-15) << k;
        EXPECT_NEAR(tr[k].x(), t * t / 2, 1e-15) << k;  // exact for linear input, x(0) = 0
        // Simpson is exact on pairs of steps; the odd samples carry the start-up error of the
        // first step (dt^2/3 instead of dt^2/2).
        EXPECT_NEAR(s13[k].x(), t * t / 2 - (k % 2 == 1 ? kDt * kDt / 6 : 0.0), 1e-15) << k;
    }
}

TEST(IntegratorTest, CosineInput) {
    const double f = 2.0;
    const double w = 2 * kPi * f;
    std::vector<Eigen::Vector3d> x(241);
    for (std::size_t k = 0; k < x.size(); ++k) {
        x[k] = Eigen::Vector3d(std::cos(w * static_cast<double>(k) * kDt), 0, 0);
    }
    const std::vector<Eigen::Vector3d> tr = run(IntegratorKind::Trapezoid, x);
    const std::vector<Eigen::Vector3d> s13 = run(IntegratorKind::Simpson13, x);
    const std::vector<Eigen::Vector3d> s38 = run(IntegratorKind::Simpson38, x);
    for (std::size_t k = 0; k < x.size(); ++k) {
        const double exact = std::sin(w * static_cast<double>(k) * kDt) / w;
        // Trapezoid error (w dt)^2 / 12 relative; Simpson fourth order on its own grid.
        EXPECT_NEAR(tr[k].x() - tr[0].x(), exact, 1e-3 / w) << k;
        if (k % 2 == 0) {
            EXPECT_NEAR(s13[k].x() - s13[0].x(), exact, 1e-6 / w) << k;
        }
        if (k % 3 == 0) {
            EXPECT_NEAR(s38[k].x() - s38[0].x(), exact, 3e-6 / w) << k;
        }
    }
}

TEST(IntegratorTest, InPlaceEqualsOutOfPlace) {
    std::vector<Eigen::Vector3d> x(37);
    for (std::size_t k = 0; k < x.size(); ++k) {
        const double t = static_cast<double>(k);
        x[k] = Eigen::Vector3d(std::sin(t), t * t, 1.0 / (1.0 + t));
    }
    for (const IntegratorKind kind : kAllKinds) {
        const std::vector<Eigen::Vector3d> expected = run(kind, x);
        std::vector<Eigen::Vector3d> buffer = x;
        integrate(kind, buffer, buffer, kDt);
        for (std::size_t k = 0; k < x.size(); ++k) {
            EXPECT_EQ(buffer[k], expected[k]) << static_cast<int>(kind) << " " << k;
        }
    }
    // Empty input does nothing.
    integrate(IntegratorKind::Simpson13, {}, {}, kDt);
}

double ideal_magnitude(double f) {
    return 1.0 / (2 * kPi * f);
}

TEST(IntegratorTest, ResponsesMatchThesisFormulas) {
    for (double f = 0.5; f < 60.0; f += 0.5) {
        const double wt = 2 * kPi * f / kFs;
        // Simpson 1/3 (Tompkins 6.3.3): -j dt (2 + cos wT) / (3 sin wT).
        const std::complex<double> s13 = integrator_response(IntegratorKind::Simpson13, f, kFs);
        const double s13_mag = kDt * (2 + std::cos(wt)) / (3 * std::sin(wt));
        EXPECT_NEAR(s13.real() / s13_mag, 0.0, 1e-9) << f;
        EXPECT_NEAR(-s13.imag() / s13_mag, 1.0, 1e-9) << f;
        // Trapezoid: -j (dt / 2) cot(wT / 2).
        const std::complex<double> tr = integrator_response(IntegratorKind::Trapezoid, f, kFs);
        const double tr_mag = kDt / 2 / std::tan(wt / 2);
        EXPECT_NEAR(tr.real() / tr_mag, 0.0, 1e-9) << f;
        EXPECT_NEAR(-tr.imag() / tr_mag, 1.0, 1e-9) << f;
        // Running sum: dt / (1 - e^{-jwT}), magnitude dt / (2 sin(wT / 2)), phase -90 + wT/2 deg.
        const std::complex<double> rs = integrator_response(IntegratorKind::RunningSum, f, kFs);
        EXPECT_NEAR(std::abs(rs), kDt / (2 * std::sin(wt / 2)), 1e-12 * std::abs(rs)) << f;
        EXPECT_NEAR(std::arg(rs), -kPi / 2 + wt / 2, 1e-12) << f;
        // Simpson 3/8: (3 dt / 8) |1 + z^-1|^3 / |1 - z^-3| = (3 dt / 8) 8 cos^3(wT/2) / (2
        // |sin(3wT/2)|).
        if (std::abs(f - kFs / 3) > 1e-9) {
            const std::complex<double> s38 = integrator_response(IntegratorKind::Simpson38, f, kFs);
            const double s38_mag = 3 * kDt / 8 * 8 * std::pow(std::cos(wt / 2), 3) /
                                   (2 * std::abs(std::sin(1.5 * wt)));
            EXPECT_NEAR(std::abs(s38) / s38_mag, 1.0, 1e-9) << f;
        }
    }
}

TEST(IntegratorTest, GainRatiosToIdealIntegrator) {
    const auto ratio = [](IntegratorKind kind, double f) {
        return std::abs(integrator_response(kind, f, kFs)) / ideal_magnitude(f);
    };
    // docs/algorithm.md B.0-5: Simpson 1/3 is x1.98 at 50 Hz and x19.7 at 59 Hz (pole at Nyquist).
    EXPECT_NEAR(ratio(IntegratorKind::Simpson13, 50.0), 1.98, 0.005);
    EXPECT_NEAR(ratio(IntegratorKind::Simpson13, 59.0), 19.7, 0.05);
    // Trapezoid attenuates towards Nyquist instead (zero at z = -1).
    EXPECT_NEAR(ratio(IntegratorKind::Trapezoid, 50.0), 1.309 / std::tan(1.309), 1e-3);
    EXPECT_LT(ratio(IntegratorKind::Trapezoid, 59.0), 0.05);
    // All four are close to ideal in the hand-motion band.
    for (const IntegratorKind kind : kAllKinds) {
        for (const double f : {0.5, 2.0, 5.0}) {
            EXPECT_NEAR(ratio(kind, f), 1.0, 0.06) << static_cast<int>(kind) << " " << f;
        }
    }
    EXPECT_NEAR(ratio(IntegratorKind::Simpson13, 5.0), 1.0, 1e-4);   // fourth order
    EXPECT_NEAR(ratio(IntegratorKind::Trapezoid, 5.0), 1.0, 0.006);  // second order: -(wT)^2/12
    EXPECT_THROW(integrator_response(IntegratorKind::Trapezoid, 1.0, 0.0), std::invalid_argument);
    EXPECT_THROW(integrator_response(IntegratorKind::Trapezoid, std::nan(""), kFs),
                 std::invalid_argument);
}

// The recursion's output for a complex exponential input is H e^{jwk} plus the free modes of the
// integrator's poles on the unit circle (constant; (-1)^k; e^{+-j 2pi k / 3}), which zero
// initial values excite and which never decay. A least-squares fit over all those modes recovers
// H from the recursion alone; it must equal integrator_response.
TEST(IntegratorTest, RecursionSteadyStateEqualsResponse) {
    using Complex = std::complex<double>;
    constexpr std::size_t kN = 600;
    for (const IntegratorKind kind : kAllKinds) {
        for (const double f : {0.7, 3.0, 11.0, 25.0, 47.0, 57.0}) {
            const double w = 2 * kPi * f / kFs;
            std::vector<Eigen::Vector3d> x(kN);
            for (std::size_t k = 0; k < kN; ++k) {
                const double phase = w * static_cast<double>(k);
                x[k] = Eigen::Vector3d(std::cos(phase), std::sin(phase), 0.0);
            }
            const std::vector<Eigen::Vector3d> y = run(kind, x);
            Eigen::MatrixXcd basis(kN, 5);
            Eigen::VectorXcd out(kN);
            for (std::size_t k = 0; k < kN; ++k) {
                const double kd = static_cast<double>(k);
                const auto row = static_cast<Eigen::Index>(k);
                basis(row, 0) = std::polar(1.0, w * kd);
                basis(row, 1) = 1.0;
                basis(row, 2) = (k % 2 == 0) ? 1.0 : -1.0;
                basis(row, 3) = std::polar(1.0, 2 * kPi * kd / 3);
                basis(row, 4) = std::polar(1.0, -2 * kPi * kd / 3);
                out(row) = Complex(y[k].x(), y[k].y());  // y for cos + j y for sin
            }
            const Eigen::VectorXcd coef = basis.colPivHouseholderQr().solve(out);
            const Complex h = integrator_response(kind, f, kFs);
            EXPECT_LT(std::abs(coef(0) - h), 1e-9 * std::abs(h))
                << "kind " << static_cast<int>(kind) << " f " << f << " fitted " << coef(0)
                << " formula " << h;
            const double residual =
                (basis * coef - out).norm() / std::sqrt(static_cast<double>(kN));
            EXPECT_LT(residual, 1e-10 * std::abs(h) + 1e-13) << static_cast<int>(kind) << " " << f;
        }
    }
}

}  // namespace
}  // namespace zstar::core::integrator_test
