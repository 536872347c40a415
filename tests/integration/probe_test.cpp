// `zstarctl probe` (run_probe) against the fake receiver on a real pty, in every dialect the fake
// speaks (dialect_cases.hpp): the written configuration, loaded as zstard loads it, makes the
// driver stream the same samples as the default dialect does, and zstard measure the same strokes.
// And the receivers that do not work: silent, garbage, hung up mid-probe, busy, missing, not
// permitted; a Freescale stick with an unknown product ID.
#include "probe.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/driver/receiver.hpp"
#include "zstar/driver/serial_byte_stream.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"

#include "asio_util.hpp"
#include "config.hpp"
#include "dialect_cases.hpp"
#include "in_process_daemon.hpp"
#include "process.hpp"
#include "service.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

constexpr unsigned kSensors = 2;
constexpr std::uint64_t kSamples = 480;

bool have_ptys() {
    return ::access("/dev/ptmx", R_OK | W_OK) == 0;
}

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

struct ProbeRun {
    int rc = -1;
    std::string out;
    double seconds = 0;
};

/// run_probe with a quick, unattended set-up; `sysfs` and `dev` default to empty directories.
ProbeRun probe(ctl::ProbeOptions o, const test::TempDir& dir) {
    std::filesystem::create_directories(dir.path() / "sys");
    std::filesystem::create_directories(dir.path() / "dev");
    if (o.sysfs_root == "/sys") {
        o.sysfs_root = dir.file("sys");
    }
    if (o.dev_root == "/dev") {
        o.dev_root = dir.file("dev");
    }
    o.yes = true;
    // 1 s, not the command line's shortest 0.5 s: on a loaded machine the fake's first frames
    // come late, and half a second of them then reads as a rate far from 30/s (exit 8).
    o.stream_seconds = 1.0;
    o.still_seconds = 0.5;
    std::istringstream in;
    std::ostringstream out;
    std::ostringstream err;
    ctl::Io io{in, out, err};
    const auto t0 = Clock::now();
    ProbeRun r;
    r.rc = ctl::run_probe(o, io);
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    r.out = out.str() + err.str();
    return r;
}

/// run_probe as the user nobody, in a child process (root may open and search anything).
/// nullopt: the child could not drop to uid 65534.
std::optional<ProbeRun> probe_as_nobody(ctl::ProbeOptions o, const test::TempDir& dir) {
    ::chmod(dir.path().c_str(), 0755);
    std::filesystem::create_directories(dir.path() / "sys");
    std::filesystem::create_directories(dir.path() / "dev");
    const std::string report = dir.file("report.txt");
    std::ofstream(report) << "";
    ::chmod(report.c_str(), 0666);
    const pid_t child = ::fork();
    if (child < 0) {
        return ProbeRun{-1, "fork failed", 0};
    }
    if (child == 0) {
        if (::setgid(65534) != 0 || ::setuid(65534) != 0) {
            ::_exit(99);
        }
        std::istringstream in;
        std::ostringstream out;
        ctl::Io io{in, out, out};
        o.yes = true;
        o.sysfs_root = dir.file("sys");
        o.dev_root = dir.file("dev");
        const int rc = ctl::run_probe(o, io);
        std::ofstream(report) << out.str();
        ::_exit(rc);
    }
    int status = 0;
    if (::waitpid(child, &status, 0) != child || !WIFEXITED(status)) {
        return ProbeRun{-1, "the child did not exit", 0};
    }
    if (WEXITSTATUS(status) == 99) {
        return std::nullopt;
    }
    return ProbeRun{WEXITSTATUS(status), slurp(report), 0};
}

struct Seen {
    std::uint64_t seq = 0;
    std::array<double, 3> g{};
    std::uint8_t buttons = 0;
};

struct Collector final : driver::ReceiverListener, driver::SampleSink {
    std::array<std::vector<Seen>, kSensors> samples;
    void on_state(driver::LinkState, std::string_view) override {}
    void on_sensor(const driver::SensorInfo&) override {}
    void on_sample(const driver::Sample& s) override {
        if (s.sensor < kSensors) {
            samples.at(s.sensor).push_back({s.seq, s.accel_g, s.buttons});
        }
    }
    void on_gap(const driver::Gap&) override {}
    void on_connected(const std::string&) override {}
    void on_disconnected(const std::error_code&, std::string_view) override {}
    [[nodiscard]] bool complete() const {
        return std::all_of(
            samples.begin(), samples.end(), [](const auto& v) { return v.size() >= kSamples; });
    }
};

fake::SampleSource recorded_source() {
    sim::SimConfig sim;
    sim.seed = 11;
    fake::ButtonSchedule schedule;
    schedule.start = 30;
    schedule.hold = 40;
    schedule.release = 40;
    return fake::button_schedule_source(fake::simulated_source(sim, kSamples), schedule);
}

/// The driver, configured by `config`, on a fresh fake in `dialect` (Fast pacing).
Collector stream_with(const fake::Dialect& dialect, const driver::ReceiverConfig& config) {
    test::TempDir dir;
    fake::PtyStickOptions options;
    options.link = dir.file("zstar3");
    options.pacing = fake::Pacing::Fast;
    options.stick.sensors = kSensors;
    options.stick.dialect = dialect;
    fake::PtyStick stick(options, recorded_source());
    stick.start();
    boost::asio::io_context io;
    Collector collector;
    driver::ReceiverOptions ro;
    ro.protocol = config;
    driver::Receiver receiver(io.get_executor(),
                              std::make_unique<driver::PathLocator>(options.link),
                              ro,
                              collector,
                              collector);
    receiver.start();
    test::run_until(
        io, [&] { return collector.complete(); }, 15s);
    receiver.stop();
    stick.stop();
    return collector;
}

using test::DialectCase;

constexpr std::uint64_t kStrokeSamples = 1260;  // per sensor: 10.5 s, button 1 pressed 4 times

/// The fake's pressed-button stroke schedule over simulated motion: buttons 1, 2, 3 in turn,
/// 0.5 s each, so a stroke (button 1) every 3 s, and buttons 2 and 3 on the bits a wrong
/// button_bits would take for button 1.
fake::SampleSource stroke_source() {
    sim::SimConfig sim;
    sim.seed = 21;
    fake::ButtonSchedule schedule;
    schedule.start = 60;
    schedule.hold = 60;
    schedule.release = 60;
    return fake::button_schedule_source(fake::simulated_source(sim, kStrokeSamples), schedule);
}

/// Equal JSON values; numbers within `relative` of each other (0: exactly equal).
void expect_same_json(const nlohmann::json& have,
                      const nlohmann::json& want,
                      double relative,
                      const std::string& where) {
    if (relative > 0 && have.is_number() && want.is_number()) {
        const double w = want.get<double>();
        EXPECT_NEAR(have.get<double>(), w, relative * std::max(1.0, std::abs(w))) << where;
    } else if (have.is_object() && want.is_object()) {
        EXPECT_EQ(have.size(), want.size()) << where << ": " << have << " vs " << want;
        for (const auto& [key, value] : want.items()) {
            ASSERT_TRUE(have.contains(key)) << where << ": no " << key;
            expect_same_json(have[key], value, relative, where + "." + key);
        }
    } else if (have.is_array() && want.is_array() && relative > 0) {
        ASSERT_EQ(have.size(), want.size()) << where;
        for (std::size_t i = 0; i < want.size(); ++i) {
            expect_same_json(have[i], want[i], relative, where + "[" + std::to_string(i) + "]");
        }
    } else {
        EXPECT_EQ(have, want) << where;
    }
}

/// The probe on a fake in each dialect, then zstard (the in-process Service, with the daemon
/// test fixture) started with the configuration the probe wrote, on a fake in the same dialect at
/// the same path.
class ProbeDialectTest : public test::InProcessDaemonTest,
                         public ::testing::WithParamInterface<DialectCase> {};

TEST_P(ProbeDialectTest, ProbeWritesAConfigWithWhichZstardMeasuresTheDefaultDialectsStrokes) {
    const DialectCase& c = GetParam();
    const std::string conf_path = dir_.file("zstard.conf");
    const std::string record = dir_.file("probe.log");
    {
        fake::PtyStickOptions options;
        options.link = link_;
        options.stick.sensors = kSensors;
        options.stick.dialect = c.dialect;
        fake::PtyStick stick(options, fake::constant_source());
        stick.start();
        ctl::ProbeOptions o;
        o.device = link_;
        o.out = conf_path;
        o.record = record;
        const ProbeRun r = probe(o, dir_);
        ASSERT_EQ(r.rc, ctl::kProbeOk) << r.out;
        EXPECT_LT(r.seconds, 20.0);
    }
    const std::string conf = slurp(conf_path);
    for (const std::string& key : c.probe_keys) {
        EXPECT_NE(conf.find("\n" + key + "\n"), std::string::npos) << key << " missing in\n"
                                                                   << conf;
    }
    for (const char* key : {"index_encoding",
                            "mask_msb_first",
                            "sample_msb_first",
                            "button_bits",
                            "strict_manage_byte"}) {
        const bool wanted =
            std::any_of(c.probe_keys.begin(), c.probe_keys.end(), [key](const std::string& k) {
                return k.rfind(key, 0) == 0;
            });
        EXPECT_EQ(conf.find(std::string("\n") + key + " ") != std::string::npos, wanted)
            << key << " in\n"
            << conf;
    }
    EXPECT_NE(conf.find("device = " + link_), std::string::npos) << conf;
    EXPECT_NE(slurp(record).find("> 43"), std::string::npos) << "the record holds the bytes sent";

    // zstard's configuration loader reads the file; the driver with it streams the samples of
    // the default dialect.
    std::string log_level;
    options_.device = "auto";  // the written file must name the device
    daemon::apply_daemon_config(daemon::ConfigFile::load(conf_path), options_, log_level);
    ASSERT_EQ(options_.device, link_) << conf;
    if (c.config.mode16) {
        // What differs in this dialect (the sample byte order, the `r` reply) only shows in
        // 16-bit mode, which the probe never turns on: zstard runs it with mode16 = true added.
        options_.receiver.protocol.mode16 = true;
    }
    static const Collector reference = stream_with({}, {});
    ASSERT_TRUE(reference.complete());
    const Collector got = stream_with(c.dialect, options_.receiver.protocol);
    ASSERT_TRUE(got.complete()) << c.name << "\n" << conf;
    for (unsigned s = 0; s < kSensors; ++s) {
        for (std::size_t i = 0; i < kSamples; ++i) {
            const Seen& want = reference.samples.at(s).at(i);
            const Seen& have = got.samples.at(s).at(i);
            ASSERT_EQ(have.seq, want.seq) << s << "/" << i;
            ASSERT_EQ(have.buttons, want.buttons) << s << "/" << i;
            for (std::size_t a = 0; a < 3; ++a) {
                ASSERT_NEAR(have.g.at(a), want.g.at(a), 1e-12) << s << "/" << i << "/" << a;
            }
        }
    }

    // And zstard with it measures the default dialect's strokes. The reference is the offline
    // pipeline on the default dialect's bytes of the same source, which the live daemon matches
    // exactly (DaemonE2ETest.StrokesMatchTheOfflinePipelineExactly; the `default` case here is
    // that live run through the probe's config).
    fake::StickConfig stick_config;
    stick_config.sensors = kSensors;
    const std::vector<nlohmann::json> expected =
        test::offline_strokes(test::source_burst(stick_config, stroke_source()));
    ASSERT_GE(expected.size(), 6U) << "the schedule makes strokes on both sensors";
    fake::PtyStickOptions stroke_stick;
    stroke_stick.pacing = fake::Pacing::Fast;
    stroke_stick.stick = stick_config;
    stroke_stick.stick.dialect = c.dialect;
    start_daemon();
    auto client = watcher();  // connected before the stick streams: no stroke is missed
    start_stick(stroke_stick, stroke_source());
    // 8-bit samples are the same bytes in every dialect, so the strokes are exactly equal;
    // 16-bit ones are scaled by the 16-bit K, equal up to rounding.
    const double tolerance = c.config.mode16 ? 1e-9 : 0.0;
    for (std::size_t i = 0; i < expected.size(); ++i) {
        auto line = client->read_class("STROKE", 10s);
        ASSERT_TRUE(line.has_value())
            << c.name << ": " << i << " of " << expected.size() << " strokes\n"
            << conf;
        auto j = nlohmann::json::parse(*line);
        j.erase("time");
        expect_same_json(j, expected[i], tolerance, c.name + " stroke " + std::to_string(i + 1));
    }
}

INSTANTIATE_TEST_SUITE_P(Dialects,
                         ProbeDialectTest,
                         ::testing::ValuesIn(test::dialect_cases_where([](const DialectCase& c) {
                             return c.probed_unattended;
                         })),
                         [](const ::testing::TestParamInfo<DialectCase>& p) {
                             return p.param.name;
                         });

class ProbeTest : public ::testing::Test {
protected:
    void SetUp() override {
        if (!have_ptys()) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
    }
    test::TempDir dir_;
};

TEST_F(ProbeTest, ButtonsPressedInTurnGiveTheirStatusBits) {
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    options.stick.dialect.button_bits = {4, 6, 2};
    auto armed = std::make_shared<std::atomic<bool>>(false);
    fake::ButtonSchedule schedule;
    schedule.start = 15;
    schedule.hold = 30;
    schedule.release = 30;
    schedule.repeat = false;
    schedule.armed = armed;
    fake::PtyStick stick(options, fake::button_schedule_source(fake::constant_source(), schedule));
    stick.start();
    ctl::ProbeOptions o;
    o.device = options.link;
    o.out = dir_.file("zstard.conf");
    o.button_timeout_s = 5.0;
    o.on_button_prompt = [armed](int button) {
        if (button == 1) {
            armed->store(true);  // the "user" starts pressing when asked for button 1
        }
    };
    const ProbeRun r = probe(o, dir_);
    ASSERT_EQ(r.rc, ctl::kProbeOk) << r.out;
    EXPECT_NE(r.out.find("button 1 -> status bit 4"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("button 3 -> status bit 2"), std::string::npos) << r.out;
    EXPECT_NE(slurp(o.out).find("\nbutton_bits = 4 6 2\n"), std::string::npos) << slurp(o.out);
}

TEST_F(ProbeTest, ButtonsNotPressedKeepTheDefaultAndSaySo) {
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    ctl::ProbeOptions o;
    o.device = options.link;
    o.out = dir_.file("zstard.conf");
    o.button_timeout_s = 0.5;
    const ProbeRun r = probe(o, dir_);
    ASSERT_EQ(r.rc, ctl::kProbeOk) << r.out;
    EXPECT_NE(r.out.find("button 2: no status bit changed (skipped)"), std::string::npos) << r.out;
    EXPECT_EQ(slurp(o.out).find("button_bits"), std::string::npos);
}

/// A pty whose master end does what `behaviour` says (nothing, garbage) on a thread.
class RawPty {
public:
    explicit RawPty(bool garbage)
        : master_(::posix_openpt(O_RDWR | O_NOCTTY)) {
        ::grantpt(master_);
        ::unlockpt(master_);
        slave_ = ::ptsname(master_);
        if (garbage) {
            thread_ = std::thread([this] {
                const std::string noise = "\xAA\x55\xF0garbage!~";
                while (!stop_) {
                    static_cast<void>(::write(master_, noise.data(), noise.size()));
                    std::this_thread::sleep_for(10ms);
                }
            });
        }
    }
    ~RawPty() {
        stop_ = true;
        if (thread_.joinable()) {
            thread_.join();
        }
        ::close(master_);
    }
    RawPty(const RawPty&) = delete;
    RawPty& operator=(const RawPty&) = delete;
    [[nodiscard]] const std::string& slave() const { return slave_; }

private:
    int master_;
    std::string slave_;
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

TEST_F(ProbeTest, SilentReceiverIsNoAnswerWithinSeconds) {
    RawPty pty(false);
    ctl::ProbeOptions o;
    o.device = pty.slave();
    const ProbeRun r = probe(o, dir_);
    EXPECT_EQ(r.rc, ctl::kProbeNoAnswer) << r.out;
    EXPECT_NE(r.out.find("FAIL no answer at all"), std::string::npos) << r.out;
    EXPECT_LT(r.seconds, 5.0);
}

TEST_F(ProbeTest, GarbageIsNoAnswerAndShowsTheBytes) {
    RawPty pty(true);
    ctl::ProbeOptions o;
    o.device = pty.slave();
    const ProbeRun r = probe(o, dir_);
    EXPECT_EQ(r.rc, ctl::kProbeNoAnswer) << r.out;
    EXPECT_NE(r.out.find("none is an answer the protocol knows"), std::string::npos) << r.out;
    EXPECT_LT(r.seconds, 5.0);
}

TEST_F(ProbeTest, HangUpMidProbeIsReportedNotHung) {
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    std::thread unplugger([&stick] {
        if (stick.wait_bursting(10s)) {
            stick.unplug(0ms);
        }
    });
    ctl::ProbeOptions o;
    o.device = options.link;
    const ProbeRun r = probe(o, dir_);
    unplugger.join();
    EXPECT_EQ(r.rc, ctl::kProbeHungUp) << r.out;
    EXPECT_NE(r.out.find("went away"), std::string::npos) << r.out;
    EXPECT_LT(r.seconds, 10.0);
}

TEST_F(ProbeTest, AReceiverThatTakesNoBytesIsNoAnswerNotAHangUp) {
    RawPty pty(false);
    // Output suspended on the tty (as a stuck USB endpoint holds it): every write blocks, and
    // nothing hangs up. The probe opens the port after this; raw mode does not restart output
    // that tcflow stopped.
    const int slave = ::open(pty.slave().c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    ASSERT_GE(slave, 0);
    ASSERT_EQ(::tcflow(slave, TCOOFF), 0);
    ctl::ProbeOptions o;
    o.device = pty.slave();
    const ProbeRun r = probe(o, dir_);
    ::close(slave);
    EXPECT_EQ(r.rc, ctl::kProbeNoAnswer) << r.out;
    EXPECT_NE(r.out.find("FAIL no answer: the receiver takes no bytes"), std::string::npos)
        << r.out;
    EXPECT_EQ(r.out.find("went away"), std::string::npos) << r.out;
    EXPECT_LT(r.seconds, 5.0);
}

TEST_F(ProbeTest, AKReplyZstardRejectsIsSaidAndStillMeasuresWithZstardsDefault) {
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    options.stick.calibration = {0, 0x3F, 0, 0x3F, 0x3F, 0x3F};  // z: 0 g and 1 g the same
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    ctl::ProbeOptions o;
    o.device = options.link;
    const ProbeRun r = probe(o, dir_);
    EXPECT_EQ(r.rc, ctl::kProbeOk) << r.out;
    // driver::parse_calibration rejects it, so zstard scales with its default 63 counts per g
    // (constant_source lies level at 63 counts: 1 g).
    EXPECT_NE(r.out.find("K rejected (58 00 3f 59 00 3f 5a 3f 3f): zstard uses 63 counts per g"),
              std::string::npos)
        << r.out;
    EXPECT_NE(r.out.find("|a| at rest 1.000 g"), std::string::npos) << r.out;
}

TEST_F(ProbeTest, AStreamFarFrom30FramesASecondIsExit8WithTheConfigWritten) {
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    options.pacing = fake::Pacing::Fast;  // frames as fast as the pty takes them
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    ctl::ProbeOptions o;
    o.device = options.link;
    o.out = dir_.file("zstard.conf");
    const ProbeRun r = probe(o, dir_);
    EXPECT_EQ(r.rc, ctl::kProbeCheckFailed) << r.out;
    EXPECT_NE(r.out.find("FAIL the configuration is written, but Stream: frame rate"),
              std::string::npos)
        << r.out;
    EXPECT_EQ(r.out.find("OK   the receiver works"), std::string::npos) << r.out;
    EXPECT_TRUE(std::filesystem::exists(o.out));
}

TEST_F(ProbeTest, APenAtRestOffOneGIsExit8AndTheConfigOnStdoutIsInTheRecord) {
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    fake::PtyStick stick(options, fake::constant_source(fake::SensorSample{{0, 0, 70}, 0}));
    stick.start();
    ctl::ProbeOptions o;
    o.device = options.link;
    o.record = dir_.file("probe.log");
    const ProbeRun r = probe(o, dir_);  // no --out: the configuration goes to stdout
    EXPECT_EQ(r.rc, ctl::kProbeCheckFailed) << r.out;
    EXPECT_NE(r.out.find("FAIL the configuration is written, but Still: |a| at rest is 1.111 g"),
              std::string::npos)
        << r.out;
    // Every line of the configuration printed is in the record, marked "|".
    const std::string record = slurp(o.record);
    const std::size_t start = r.out.find("# zstard configuration written by");
    ASSERT_NE(start, std::string::npos) << r.out;
    std::istringstream printed(r.out.substr(start));
    unsigned lines = 0;
    for (std::string line; std::getline(printed, line) && !line.empty(); ++lines) {
        EXPECT_NE(record.find(" | " + line + "\n"), std::string::npos) << line << "\n" << record;
    }
    EXPECT_GE(lines, 3U) << r.out;
}

/// zstarctl itself, for what only the program has: the Ctrl-C handler and standard input.
class ProbeProgramTest : public ProbeTest {
protected:
    test::Process start_probe(std::vector<std::string> args, int stdin_fd = -1) {
        args.insert(args.begin(), {ZSTARCTL_EXE, "probe", "--device", link_});
        return test::Process(std::move(args), output_, {}, stdin_fd);
    }
    void start_stick() {
        fake::PtyStickOptions options;
        options.link = link_;
        stick_ = std::make_unique<fake::PtyStick>(options, fake::constant_source());
        stick_->start();
    }
    std::string link_ = dir_.file("zstar3");
    std::string output_ = dir_.file("output.txt");
    std::string conf_ = dir_.file("zstard.conf");
    std::unique_ptr<fake::PtyStick> stick_;
};

TEST_F(ProbeProgramTest, CtrlCInsideAStepStopsAtOnceWritesNothingAndExits130) {
    start_stick();
    test::Process p = start_probe({"--yes", "--out", conf_});
    ASSERT_TRUE(p.started());
    // The Talk step bursts to learn the mask byte order: Ctrl-C comes inside that read.
    ASSERT_TRUE(stick_->wait_bursting(10s)) << test::slurp(output_);
    const auto t0 = Clock::now();
    p.signal(SIGINT);
    const std::optional<int> rc = p.wait(5s);
    const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    ASSERT_TRUE(rc.has_value()) << test::slurp(output_);
    EXPECT_EQ(*rc, ctl::kProbeInterrupted) << test::slurp(output_);
    EXPECT_LT(seconds, 1.0) << test::slurp(output_);
    EXPECT_FALSE(std::filesystem::exists(conf_)) << test::slurp(output_);
    EXPECT_NE(test::slurp(output_).find("FAIL interrupted (Ctrl-C)"), std::string::npos)
        << test::slurp(output_);
}

TEST_F(ProbeProgramTest, APartialLineTypedDoesNotHoldUpTheButtonStep) {
    start_stick();
    std::array<int, 2> keyboard{};
    ASSERT_EQ(::pipe2(keyboard.data(), O_CLOEXEC), 0);
    ASSERT_EQ(::write(keyboard[1], "ab", 2), 2);  // typed, and no Enter (the pipe stays open)
    test::Process p = start_probe({"--yes",
                                   "--button-timeout",
                                   "0.5",
                                   "--stream-seconds",
                                   "1",
                                   "--still-seconds",
                                   "0.5",
                                   "--out",
                                   conf_},
                                  keyboard[0]);
    ::close(keyboard[0]);
    const std::optional<int> rc = p.wait(20s);
    ::close(keyboard[1]);
    ASSERT_TRUE(rc.has_value()) << "the probe waited for the rest of the line\n"
                                << test::slurp(output_);
    EXPECT_EQ(*rc, ctl::kProbeOk) << test::slurp(output_);
    EXPECT_NE(test::slurp(output_).find("button 3: no status bit changed (skipped)"),
              std::string::npos)
        << test::slurp(output_);
}

TEST_F(ProbeTest, PortHeldByZstardIsRefusedWithHowToStopIt) {
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    boost::asio::io_context io;
    std::error_code ec;
    auto holder = driver::SerialByteStream::open(io.get_executor(), options.link, {}, ec);
    ASSERT_FALSE(ec) << ec.message();
    ctl::ProbeOptions o;
    o.device = options.link;
    const ProbeRun r = probe(o, dir_);
    EXPECT_EQ(r.rc, ctl::kProbeBusy) << r.out;
    EXPECT_NE(r.out.find("systemctl stop zstard"), std::string::npos) << r.out;
    EXPECT_TRUE(stick.host_bytes().empty()) << "nothing was sent to a port someone else holds";
}

TEST_F(ProbeTest, LateRepliesAreWaitedForAndNotReadAsTheNextCommands) {
    // Every reply 350 ms after its command, past the 300 ms time-out: each comes during the wait
    // for a quiet line. Read as the next command's reply instead, the `N` reply would pass for
    // the `W` reply, and the ASCII index or the mask order would be missed.
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    options.reply_delay = 350ms;
    options.stick.dialect.ascii_index = true;
    options.stick.dialect.mask_lsb_first = true;  // n answers 01 00: sensor 0, or 8 MSB first
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    ctl::ProbeOptions o;
    o.device = options.link;
    o.out = dir_.file("zstard.conf");
    const ProbeRun r = probe(o, dir_);
    ASSERT_EQ(r.rc, ctl::kProbeOk) << r.out;
    EXPECT_NE(r.out.find("replies came after the driver's 300 ms time-out"), std::string::npos)
        << r.out;
    EXPECT_NE(r.out.find("answers: index ASCII, mask LSB first, sensors 0,"), std::string::npos)
        << r.out;
    const std::string config = slurp(o.out);
    EXPECT_NE(config.find("\nindex_encoding = ascii\n"), std::string::npos) << config;
    EXPECT_NE(config.find("\nmask_msb_first = false\n"), std::string::npos) << config;
    EXPECT_NE(r.out.find("K 0g/1g"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("K rejected"), std::string::npos) << r.out;
}

TEST_F(ProbeTest, AStickThatAnswersOnlyWithDtrIsFoundAfterAssertingIt) {
    // A pty has no modem lines: the probe's TIOCMBIS is replaced by a hook that raises the
    // fake's DTR. Everything else (the silence before, the retry, the steps after) is the pty.
    fake::PtyStickOptions options;
    options.link = dir_.file("zstar3");
    options.stick.dialect.needs_dtr = true;
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();
    ctl::ProbeOptions o;
    o.device = options.link;
    o.out = dir_.file("zstard.conf");
    int raised = 0;
    o.assert_modem_lines = [&stick, &raised](int) {
        ++raised;
        stick.set_dtr(true);
        return true;
    };
    const ProbeRun r = probe(o, dir_);
    ASSERT_EQ(r.rc, ctl::kProbeOk) << r.out;
    EXPECT_EQ(raised, 1);
    EXPECT_NE(r.out.find("no reply to C; asserted DTR and RTS, trying again"), std::string::npos)
        << r.out;
    EXPECT_NE(r.out.find("it answers only with DTR/RTS asserted"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("OK   the receiver works with this configuration"), std::string::npos)
        << r.out;

    // Without the lines (a port that has none), the same stick stays silent: no answer.
    fake::PtyStickOptions silent_options = options;
    silent_options.link = dir_.file("zstar3-silent");
    fake::PtyStick silent(silent_options, fake::constant_source());
    silent.start();
    o.device = silent_options.link;
    o.assert_modem_lines = [](int) {
        return false;
    };
    const ProbeRun s = probe(o, dir_);
    EXPECT_EQ(s.rc, ctl::kProbeNoAnswer) << s.out;
    EXPECT_NE(s.out.find("DTR/RTS cannot be set on this port"), std::string::npos) << s.out;
}

TEST_F(ProbeTest, MissingDeviceIsNoDevice) {
    ctl::ProbeOptions o;
    o.device = dir_.file("no-such-tty");
    const ProbeRun r = probe(o, dir_);
    EXPECT_EQ(r.rc, ctl::kProbeNoDevice) << r.out;
    o.device = "auto";  // and nothing in (the test's empty) sysfs
    const ProbeRun a = probe(o, dir_);
    EXPECT_EQ(a.rc, ctl::kProbeNoDevice) << a.out;
    EXPECT_NE(a.out.find("plug the receiver in"), std::string::npos) << a.out;
}

TEST_F(ProbeTest, PermissionDeniedIsExplained) {
    const std::string tty = dir_.file("ttyACM9");
    std::ofstream(tty) << "";
    ::chmod(tty.c_str(), 0600);
    ctl::ProbeOptions o;
    o.device = tty;
    if (::geteuid() != 0) {
        ::chmod(tty.c_str(), 0000);
        const ProbeRun r = probe(o, dir_);
        EXPECT_EQ(r.rc, ctl::kProbePermission) << r.out;
        EXPECT_NE(r.out.find("usermod -aG"), std::string::npos) << r.out;
        return;
    }
    // root may open anything: the probe runs as nobody
    const std::optional<ProbeRun> r = probe_as_nobody(o, dir_);
    if (!r) {
        GTEST_SKIP() << "cannot drop to uid 65534";
    }
    EXPECT_EQ(r->rc, ctl::kProbePermission) << r->out;
    EXPECT_NE(r->out.find("usermod -aG"), std::string::npos) << r->out;
}

TEST_F(ProbeTest, AFolderClosedToTheUserOnTheWayIsAPermissionNotAMissingDevice) {
    // /closed/ttyACM9 exists, but nobody may look into /closed.
    if (::geteuid() != 0) {
        GTEST_SKIP() << "needs root to run the probe as another user";
    }
    const std::filesystem::path closed = dir_.path() / "closed";
    std::filesystem::create_directories(closed);
    std::ofstream(closed / "ttyACM9") << "";
    ::chmod(closed.c_str(), 0700);
    ctl::ProbeOptions o;
    o.device = (closed / "ttyACM9").string();
    const std::optional<ProbeRun> r = probe_as_nobody(o, dir_);
    if (!r) {
        GTEST_SKIP() << "cannot drop to uid 65534";
    }
    EXPECT_EQ(r->rc, ctl::kProbePermission) << r->out;
    EXPECT_NE(r->out.find("usermod -aG"), std::string::npos) << r->out;
    EXPECT_EQ(r->out.find("does not exist"), std::string::npos) << r->out;
}

/// A sysfs tree with one CDC-ACM tty on a Freescale device of product `pid`.
void fake_sysfs(const std::filesystem::path& sys, std::uint16_t pid) {
    namespace fs = std::filesystem;
    const fs::path usb = sys / "devices/pci0000:00/usb1/1-2";
    fs::create_directories(usb / "1-2:1.0/tty/ttyACM0");
    std::ofstream(usb / "idVendor") << "15a2\n";
    std::array<char, 8> hex{};
    std::snprintf(hex.data(), hex.size(), "%04x", static_cast<unsigned>(pid));
    std::ofstream(usb / "idProduct") << hex.data() << "\n";
    std::ofstream(usb / "serial") << "ZS3-0001\n";
    fs::create_directories(sys / "class/tty/ttyACM0");
    fs::create_directory_symlink(usb / "1-2:1.0", sys / "class/tty/ttyACM0/device");
    fs::create_directories(sys / "bus/usb/devices");
    fs::create_directory_symlink(usb, sys / "bus/usb/devices/1-2");
}

TEST(ProbeFindTest, UnknownFreescaleProductIsListedWithTheUdevRuleToAdd) {
    test::TempDir dir;
    fake::Dialect stick;
    stick.usb_product_id = 0x0777;  // a stick that is not the original ZSTAR's 0x0120
    fake_sysfs(dir.path() / "sys", stick.usb_product_id);
    ctl::ProbeOptions o;
    o.sysfs_root = dir.file("sys");
    const ProbeRun r = probe(o, dir);  // /dev/ttyACM0 is not in the test's dev directory
    EXPECT_NE(r.out.find("usb 15a2:0777 at 1-2  serial ZS3-0001"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("usb_product_ids = 0x0777"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("ATTRS{idProduct}==\"0777\""), std::string::npos) << r.out;
    EXPECT_EQ(r.rc, ctl::kProbeNoDevice) << r.out;
}

TEST(ProbeFindTest, DefaultProductIsSaidToBePickedByAuto) {
    test::TempDir dir;
    fake_sysfs(dir.path() / "sys", fake::Dialect{}.usb_product_id);
    ctl::ProbeOptions o;
    o.sysfs_root = dir.file("sys");
    const ProbeRun r = probe(o, dir);
    EXPECT_NE(r.out.find("`--device auto` picks it"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("usb_product_ids"), std::string::npos) << r.out;
}

}  // namespace
}  // namespace zstar
