// zstarctl probe's Find step inside a umockdev test bed (an emulated sysfs and /dev, the same
// devices as the driver's USB discovery tests): a Freescale stick with a product ID zstard does
// not know is listed with the key and the udev rule line to add, and a tty this user may not
// open is explained instead of failing with errno text.
#include <array>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>

#include <linux/capability.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <umockdev.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "probe.hpp"
#include "process.hpp"
#include "test_util.hpp"
#include "umockdev_devices.hpp"

namespace zstar {
namespace {

using test::MockUsb;

class ProbeUsbTest : public test::UmockdevTest {
protected:
    /// The probe as `zstarctl probe --yes` runs it: /sys and /dev are the test bed's.
    static int probe(ctl::ProbeOptions o, std::string& out) {
        o.yes = true;
        o.stream_seconds = 0.5;
        o.still_seconds = 0.5;
        std::istringstream in;
        std::ostringstream text;
        ctl::Io io{in, text, text};
        const int rc = ctl::run_probe(o, io);
        out = text.str();
        return rc;
    }
};

TEST_F(ProbeUsbTest, AFreescaleStickWithAnUnknownProductIdIsListedWithTheUdevRuleToAdd) {
    test::add_mock_usb(testbed_, MockUsb{.pid = 0x0777, .serial = "ZS3-0777"});
    std::string out;
    const int rc = probe(ctl::ProbeOptions{}, out);  // --device auto
    EXPECT_NE(out.find("/dev/ttyACM0  usb 15a2:0777 at 1-2  serial ZS3-0777"), std::string::npos)
        << out;
    EXPECT_NE(out.find("Freescale with product 0777: `auto` does not pick it by default"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("\n        [daemon] usb_product_ids = 0x0777\n"), std::string::npos) << out;
    EXPECT_NE(out.find("\n        SUBSYSTEMS==\"usb\", ATTRS{idVendor}==\"15a2\", "
                       "ATTRS{idProduct}==\"0777\", GROUP=\"zstar-dev\""),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("OK   using /dev/ttyACM0 (Freescale)"), std::string::npos) << out;
    // The test bed's tty is no receiver: the Talk step says so, with a verdict and an exit code.
    EXPECT_NE(rc, ctl::kProbeOk) << out;
    EXPECT_NE(out.find("probe: exit " + std::to_string(rc)), std::string::npos) << out;
}

TEST_F(ProbeUsbTest, AStickWithTheDefaultProductIdNeedsNoRule) {
    test::add_mock_usb(testbed_, MockUsb{});
    std::string out;
    static_cast<void>(probe(ctl::ProbeOptions{}, out));
    EXPECT_NE(out.find("15a2:0120"), std::string::npos) << out;
    EXPECT_NE(out.find("`--device auto` picks it with the default config"), std::string::npos)
        << out;
    EXPECT_EQ(out.find("usb_product_ids"), std::string::npos) << out;
}

TEST_F(ProbeUsbTest, ATtyThisUserMayNotOpenIsExplained) {
    test::add_mock_usb(testbed_, MockUsb{.pid = 0x0777});
    // The test bed's root directory is ours to free (g_free), as every gchar* umockdev returns.
    gchar* root_dir = umockdev_testbed_get_root_dir(testbed_);
    const std::string root = root_dir;
    g_free(root_dir);
    const std::string node = root + "/dev/ttyACM0";
    ASSERT_TRUE(std::filesystem::exists(node)) << node;
    ::chmod(node.c_str(), 0000);
    ctl::ProbeOptions o;
    if (::geteuid() != 0) {
        std::string out;
        EXPECT_EQ(probe(o, out), ctl::kProbePermission) << out;
        EXPECT_NE(out.find("FAIL permission denied opening /dev/ttyACM0"), std::string::npos)
            << out;
        EXPECT_NE(out.find("usermod -aG"), std::string::npos) << out;
        return;
    }
    // root may open anything: the probe runs in a child process without the capabilities that
    // override file modes. It stays uid 0, because umockdev emulates the tty over a socket in
    // its root-owned test bed, which another user may not connect to.
    test::TempDir dir;
    const std::string report = dir.file("report.txt");
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        __user_cap_header_struct header{_LINUX_CAPABILITY_VERSION_3, 0};
        std::array<__user_cap_data_struct, 2> caps{};
        if (::syscall(SYS_capget, &header, caps.data()) != 0) {
            ::_exit(99);
        }
        constexpr unsigned kOverrides = (1U << CAP_DAC_OVERRIDE) | (1U << CAP_DAC_READ_SEARCH);
        caps[0].effective &= ~kOverrides;
        caps[0].permitted &= ~kOverrides;
        if (::syscall(SYS_capset, &header, caps.data()) != 0) {
            ::_exit(99);
        }
        std::string out;
        const int rc = probe(o, out);
        std::FILE* f = std::fopen(report.c_str(), "w");
        if (f != nullptr) {
            std::fputs(out.c_str(), f);
            std::fclose(f);
        }
        ::_exit(rc);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status)) << "the probe crashed";
    if (WEXITSTATUS(status) == 99) {
        GTEST_SKIP() << "cannot drop CAP_DAC_OVERRIDE";
    }
    const std::string out = test::slurp(report);
    EXPECT_EQ(WEXITSTATUS(status), ctl::kProbePermission) << out;
    EXPECT_NE(out.find("15a2:0777"), std::string::npos) << "Find still lists it\n" << out;
    EXPECT_NE(out.find("FAIL permission denied opening /dev/ttyACM0"), std::string::npos) << out;
    EXPECT_NE(out.find("usermod -aG"), std::string::npos) << out;
}

}  // namespace
}  // namespace zstar
