// Every receiver dialect the fake speaks (fake::Dialect; the table in dialect_cases.hpp), on a
// real pty: the driver configured with the matching ReceiverConfig streams the same samples (g,
// buttons, sequence) as the default dialect; configured with the default instead, it does not.
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "zstar/driver/receiver.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"

#include "asio_util.hpp"
#include "dialect_cases.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;

constexpr unsigned kSensors = 2;
constexpr std::uint64_t kSamples = 720;  // per sensor: 6 s at 120 Hz, two rounds of presses

struct Seen {
    std::uint64_t seq = 0;
    std::array<double, 3> g{};
    std::uint8_t buttons = 0;
};

struct Collector final : driver::ReceiverListener, driver::SampleSink {
    std::array<std::vector<Seen>, kSensors> samples;
    std::uint64_t other_sensors = 0;
    void on_state(driver::LinkState, std::string_view) override {}
    void on_sensor(const driver::SensorInfo&) override {}
    void on_sample(const driver::Sample& s) override {
        if (s.sensor >= kSensors) {
            ++other_sensors;
            return;
        }
        samples.at(s.sensor).push_back({s.seq, s.accel_g, s.buttons});
    }
    void on_gap(const driver::Gap&) override {}
    void on_connected(const std::string&) override {}
    void on_disconnected(const std::error_code&, std::string_view) override {}
    [[nodiscard]] bool complete() const {
        return std::all_of(
            samples.begin(), samples.end(), [](const auto& v) { return v.size() >= kSamples; });
    }
};

using test::DialectCase;

/// One run of the simulator (with scheduled button presses) through `dialect`, read with
/// `config`. Returns what the driver decoded, or nothing complete within `timeout`.
Collector run(const fake::Dialect& dialect,
              const driver::ReceiverConfig& config,
              std::chrono::milliseconds timeout = 15s) {
    test::TempDir dir;
    fake::PtyStickOptions options;
    options.link = dir.file("zstar3");
    options.pacing = fake::Pacing::Fast;
    options.stick.sensors = kSensors;
    options.stick.dialect = dialect;
    sim::SimConfig sim;
    sim.seed = 7;
    fake::ButtonSchedule schedule;
    schedule.start = 60;
    schedule.hold = 60;
    schedule.release = 60;
    fake::SampleSource source =
        fake::button_schedule_source(fake::simulated_source(sim, kSamples), schedule);
    fake::PtyStick stick(options, source);
    stick.start();
    boost::asio::io_context io;
    Collector collector;
    driver::ReceiverOptions receiver_options;
    receiver_options.protocol = config;
    driver::Receiver receiver(io.get_executor(),
                              std::make_unique<driver::PathLocator>(options.link),
                              receiver_options,
                              collector,
                              collector);
    receiver.start();
    test::run_until(
        io, [&] { return collector.complete(); }, timeout);
    receiver.stop();
    stick.stop();
    return collector;
}

class DialectPtyTest : public ::testing::TestWithParam<DialectCase> {
protected:
    void SetUp() override {
        if (::access("/dev/ptmx", R_OK | W_OK) != 0) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
    }
};

TEST_P(DialectPtyTest, MatchingConfigStreamsWhatTheDefaultDialectStreams) {
    static const Collector reference = run({}, {});
    ASSERT_TRUE(reference.complete());
    // The schedule really pressed every button (else the button cases prove nothing).
    std::uint8_t pressed = 0;
    for (const Seen& s : reference.samples[0]) {
        pressed |= s.buttons;
    }
    ASSERT_EQ(pressed, 0b111);

    const DialectCase& c = GetParam();
    const Collector got = run(c.dialect, c.config);
    ASSERT_TRUE(got.complete()) << c.name << ": " << got.samples[0].size() << " and "
                                << got.samples[1].size() << " samples";
    EXPECT_EQ(got.other_sensors, 0U);
    for (unsigned sensor = 0; sensor < kSensors; ++sensor) {
        for (std::size_t i = 0; i < kSamples; ++i) {
            const Seen& want = reference.samples.at(sensor).at(i);
            const Seen& have = got.samples.at(sensor).at(i);
            ASSERT_EQ(have.seq, want.seq) << "sensor " << sensor << " sample " << i;
            ASSERT_EQ(have.buttons, want.buttons) << "sensor " << sensor << " sample " << i;
            for (std::size_t axis = 0; axis < 3; ++axis) {
                // 16-bit samples scale by the 16-bit K: equal up to rounding
                ASSERT_NEAR(have.g.at(axis), want.g.at(axis), 1e-12)
                    << "sensor " << sensor << " sample " << i << " axis " << axis;
            }
        }
    }
}

INSTANTIATE_TEST_SUITE_P(Dialects,
                         DialectPtyTest,
                         // the default dialect is the reference itself
                         ::testing::ValuesIn(test::dialect_cases_where([](const DialectCase& c) {
                             return c.name != "default";
                         })),
                         [](const ::testing::TestParamInfo<DialectCase>& p) {
                             return p.param.name;
                         });

// The dialects are real differences: the default configuration does not read them right.
TEST(DialectMismatchTest, DefaultConfigFailsOnEachNonDefaultDialect) {
    if (::access("/dev/ptmx", R_OK | W_OK) != 0) {
        GTEST_SKIP() << "/dev/ptmx is not available";
    }
    fake::Dialect ascii;
    ascii.ascii_index = true;
    EXPECT_FALSE(run(ascii, {}, 3s).complete()) << "a raw N index gets no reply";

    fake::Dialect buttons;
    buttons.button_bits = {5, 6, 7};
    const Collector no_buttons = run(buttons, {}, 10s);
    ASSERT_TRUE(no_buttons.complete());
    for (const Seen& s : no_buttons.samples[0]) {
        ASSERT_EQ(s.buttons, 0U) << "bits 5-7 are not buttons to the default map";
    }
}

}  // namespace
}  // namespace zstar
