// `zstarctl probe` (run_probe) against the fake receiver on a real pty, in every dialect the fake
// speaks: the written configuration, loaded as zstard loads it, makes the driver stream the same
// samples as the default dialect does. And the receivers that do not work: silent, garbage, hung
// up mid-probe, busy, missing, not permitted; a Freescale stick with an unknown product ID.
#include "probe.hpp"

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <ostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "zstar/driver/receiver.hpp"
#include "zstar/driver/serial_byte_stream.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"

#include "asio_util.hpp"
#include "config.hpp"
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
    o.stream_seconds = 1.0;
    o.still_seconds = 1.0;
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

struct DialectCase {
    std::string name;
    fake::Dialect dialect;
    std::vector<std::string> keys;  ///< lines the written config must hold
};

std::vector<DialectCase> dialect_cases() {
    std::vector<DialectCase> out;
    auto add = [&out](std::string name, std::vector<std::string> keys, auto setup) {
        DialectCase c{std::move(name), {}, std::move(keys)};
        setup(c.dialect);
        out.push_back(std::move(c));
    };
    add("default", {}, [](fake::Dialect&) {});
    add("capital_z", {}, [](fake::Dialect& d) { d.r_reply = 'Z'; });
    add("ascii_index", {"index_encoding = ascii"}, [](fake::Dialect& d) { d.ascii_index = true; });
    add("mask_lsb_first", {"mask_msb_first = false"}, [](fake::Dialect& d) {
        d.mask_lsb_first = true;
    });
    add("sample_lsb_first", {"sample_msb_first = false"}, [](fake::Dialect& d) {
        d.sample_lsb_first = true;
    });
    add("ascii_index_and_mask_lsb_first",
        {"index_encoding = ascii", "mask_msb_first = false"},
        [](fake::Dialect& d) {
            d.ascii_index = true;
            d.mask_lsb_first = true;
        });
    add("capital_z_sample_lsb_mask_lsb",
        {"sample_msb_first = false", "mask_msb_first = false"},
        [](fake::Dialect& d) {
            d.r_reply = 'Z';
            d.sample_lsb_first = true;
            d.mask_lsb_first = true;
        });
    return out;
}

/// The case's name, not its bytes, in test output and ctest's test names.
void PrintTo(const DialectCase& c, std::ostream* os) {
    *os << c.name;
}

class ProbeDialectTest : public ::testing::TestWithParam<DialectCase> {
protected:
    void SetUp() override {
        if (!have_ptys()) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
    }
};

TEST_P(ProbeDialectTest, ProbeWritesAConfigThatStreamsLikeTheDefaultDialect) {
    const DialectCase& c = GetParam();
    test::TempDir dir;
    fake::PtyStickOptions options;
    options.link = dir.file("zstar3");
    options.stick.sensors = kSensors;
    options.stick.dialect = c.dialect;
    fake::PtyStick stick(options, fake::constant_source());
    stick.start();

    ctl::ProbeOptions o;
    o.device = options.link;
    o.out = dir.file("zstard.conf");
    o.record = dir.file("probe.log");
    const ProbeRun r = probe(o, dir);
    stick.stop();
    ASSERT_EQ(r.rc, ctl::kProbeOk) << r.out;
    EXPECT_LT(r.seconds, 20.0);
    const std::string conf = slurp(o.out);
    for (const std::string& key : c.keys) {
        EXPECT_NE(conf.find("\n" + key + "\n"), std::string::npos) << key << " missing in\n"
                                                                   << conf;
    }
    for (const char* key : {"index_encoding",
                            "mask_msb_first",
                            "sample_msb_first",
                            "button_bits",
                            "strict_manage_byte"}) {
        const bool wanted = std::any_of(c.keys.begin(), c.keys.end(), [key](const std::string& k) {
            return k.rfind(key, 0) == 0;
        });
        EXPECT_EQ(conf.find(std::string("\n") + key + " ") != std::string::npos, wanted)
            << key << " in\n"
            << conf;
    }
    EXPECT_NE(conf.find("device = " + options.link), std::string::npos) << conf;
    EXPECT_NE(slurp(o.record).find("> 43"), std::string::npos) << "the record holds the bytes sent";

    // zstard's configuration loader reads the file; the driver with it streams as the default.
    daemon::ServiceOptions service;
    std::string log_level;
    daemon::apply_daemon_config(daemon::ConfigFile::load(o.out), service, log_level);
    driver::ReceiverConfig config = service.receiver.protocol;
    if (c.dialect.sample_lsb_first) {
        config.mode16 = true;  // the byte order of samples only shows in 16-bit mode
    }
    static const Collector reference = stream_with({}, {});
    ASSERT_TRUE(reference.complete());
    const Collector got = stream_with(c.dialect, config);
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
}

INSTANTIATE_TEST_SUITE_P(Dialects,
                         ProbeDialectTest,
                         ::testing::ValuesIn(dialect_cases()),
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
    // root may open anything: the probe runs as nobody in a child process
    const std::string report = dir_.file("report.txt");
    ::chmod(dir_.path().c_str(), 0755);
    std::filesystem::create_directories(dir_.path() / "sys");
    std::filesystem::create_directories(dir_.path() / "dev");
    std::ofstream(report) << "";
    ::chmod(report.c_str(), 0666);
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        if (::setgid(65534) != 0 || ::setuid(65534) != 0) {
            ::_exit(99);
        }
        std::istringstream in;
        std::ostringstream out;
        ctl::Io io{in, out, out};
        o.yes = true;
        o.sysfs_root = dir_.file("sys");
        o.dev_root = dir_.file("dev");
        const int rc = ctl::run_probe(o, io);
        std::ofstream(report) << out.str();
        ::_exit(rc);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status));
    if (WEXITSTATUS(status) == 99) {
        GTEST_SKIP() << "cannot drop to uid 65534";
    }
    EXPECT_EQ(WEXITSTATUS(status), ctl::kProbePermission) << slurp(report);
    EXPECT_NE(slurp(report).find("usermod -aG"), std::string::npos) << slurp(report);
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
