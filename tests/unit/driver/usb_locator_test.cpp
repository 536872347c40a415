// USB discovery against a umockdev test bed (emulated sysfs, udev and uevents): real libusb
// enumeration and hot-plug, the sysfs tty mapping, and PathLocator.
#include "zstar/driver/usb_locator.hpp"

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <umockdev.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "zstar/driver/device_locator.hpp"
#include "zstar/driver/error.hpp"

namespace zstar::driver {
namespace {

using namespace std::chrono_literals;

/// umockdev-wrapper preloads libumockdev-preload, which redirects /sys, /dev and udev into the
/// test bed. Without it, libusb would see the host's real bus, so the tests skip. (In umockdev
/// 0.17.16, umockdev_in_mock_environment() reports false under umockdev-wrapper, so look at
/// LD_PRELOAD too.)
bool under_umockdev() {
    const char* preload = std::getenv("LD_PRELOAD");
    return umockdev_in_mock_environment() != 0 ||
           (preload != nullptr && std::strstr(preload, "libumockdev-preload") != nullptr);
}

bool wait_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!predicate()) {
        if (std::chrono::steady_clock::now() > deadline) {
            return false;
        }
        std::this_thread::sleep_for(5ms);
    }
    return true;
}

struct MockUsb {
    std::uint8_t bus = 1;
    std::string port_path = "1-2";  ///< sysfs name; "1-3.4" sits behind the hub "1-3"
    std::uint8_t devnum = 2;
    std::uint16_t vid = kFreescaleVendorId;
    std::uint16_t pid = 0x0120;
    std::uint8_t device_class = 0x02;  ///< CDC; 0x09 for a hub
    std::string serial = "ABC123";     ///< sysfs `serial` attribute; empty: none
    std::uint8_t serial_index = 3;     ///< iSerialNumber in the descriptor
    std::string tty = "ttyACM0";       ///< empty: no interface and no tty child
};

std::string hex_byte(unsigned v) {
    std::array<char, 3> buf{};
    std::snprintf(buf.data(), buf.size(), "%02X", v & 0xFFU);
    return buf.data();
}

/// Device descriptor (18 bytes) plus a minimal configuration descriptor, as the kernel exposes
/// them in the sysfs `descriptors` attribute (multi-byte fields little-endian, as on the wire).
std::string descriptors_hex(const MockUsb& d) {
    std::string h =
        "1201"
        "0002";  // bLength, bDescriptorType, bcdUSB 2.00
    h += hex_byte(d.device_class) +
         "00"
         "00"
         "40";
    h += hex_byte(d.vid) + hex_byte(d.vid >> 8U) + hex_byte(d.pid) + hex_byte(d.pid >> 8U);
    h += "0001"
         "01"
         "02" +
         hex_byte(d.serial_index) + "01";
    h += "09020900"
         "00"
         "01"
         "00"
         "80"
         "32";  // config 1, no interfaces, 100 mA
    return h;
}

std::string three_digits(unsigned v) {
    std::array<char, 8> buf{};
    std::snprintf(buf.data(), buf.size(), "%03u", v);
    return buf.data();
}

/// The parent chain in sysfs: usbN, then one directory per hub level ("1-3" for "1-3.4").
std::string device_syspath(const MockUsb& d) {
    std::string path = "/devices/pci0000:00/0000:00:14.0/usb" + std::to_string(d.bus);
    const std::size_t dash = d.port_path.find('-');
    std::size_t pos = d.port_path.find('.', dash);
    while (pos != std::string::npos) {
        path += "/" + d.port_path.substr(0, pos);
        pos = d.port_path.find('.', pos + 1);
    }
    return path + "/" + d.port_path;
}

/// umockdev-record's text format (see umockdev_testbed_add_from_string).
std::string describe_device(const MockUsb& d) {
    const std::string node = "bus/usb/" + three_digits(d.bus) + "/" + three_digits(d.devnum);
    const std::string desc = descriptors_hex(d);
    std::string s = "P: " + device_syspath(d) + "\n";
    s += "N: " + node + "=" + desc + "\n";
    s += "E: SUBSYSTEM=usb\nE: DEVTYPE=usb_device\n";
    s += "E: BUSNUM=" + three_digits(d.bus) + "\nE: DEVNUM=" + three_digits(d.devnum) + "\n";
    s += "E: DEVNAME=/dev/" + node + "\n";
    // Attribute values end in a newline like real sysfs files (libusb warns otherwise).
    s += "A: busnum=" + std::to_string(d.bus) + "\\n\n";
    s += "A: devnum=" + std::to_string(d.devnum) + "\\n\n";
    s += "A: idVendor=" + hex_byte(d.vid >> 8U) + hex_byte(d.vid) + "\\n\n";
    s += "A: idProduct=" + hex_byte(d.pid >> 8U) + hex_byte(d.pid) + "\\n\n";
    s += "A: speed=12\\n\nA: bConfigurationValue=1\\n\n";
    if (!d.serial.empty()) {
        s += "A: serial=" + d.serial + "\\n\n";
    }
    s += "H: descriptors=" + desc + "\n\n";
    if (!d.tty.empty()) {
        const std::string intf = device_syspath(d) + "/" + d.port_path + ":1.0";
        s += "P: " + intf + "\n";
        s += "E: SUBSYSTEM=usb\nE: DEVTYPE=usb_interface\nE: DRIVER=cdc_acm\n";
        s += "A: bInterfaceClass=02\\n\nA: bInterfaceNumber=00\\n\n\n";
        s += "P: " + intf + "/tty/" + d.tty + "\n";
        s += "N: " + d.tty + "\n";
        s += "E: SUBSYSTEM=tty\nE: DEVNAME=/dev/" + d.tty + "\nE: MAJOR=166\nE: MINOR=0\n";
        s += "A: dev=166:0\\n\n\n";
    }
    return s;
}

class UsbLocatorTest : public ::testing::Test {
protected:
    void SetUp() override {
        if (!under_umockdev()) {
            GTEST_SKIP() << "needs umockdev: run through ctest (umockdev-wrapper)";
        }
        testbed_ = umockdev_testbed_new();
        ASSERT_NE(testbed_, nullptr);
    }
    void TearDown() override {
        if (testbed_ != nullptr) {
            g_object_unref(testbed_);
        }
    }

    /// Adds the device (and, if it has one, its interface and tty); returns its syspath.
    std::string add(const MockUsb& d) {
        GError* error = nullptr;
        const std::string text = describe_device(d);
        if (umockdev_testbed_add_from_string(testbed_, text.c_str(), &error) == 0) {
            ADD_FAILURE() << "umockdev rejected the device: " << error->message << "\n" << text;
            g_error_free(error);
        }
        return "/sys" + device_syspath(d);
    }

    /// A hub so that devices behind it get the right port chain.
    void add_hub(std::uint8_t bus, const std::string& port_path, std::uint8_t devnum) {
        MockUsb hub;
        hub.bus = bus;
        hub.port_path = port_path;
        hub.devnum = devnum;
        hub.vid = 0x05E3;
        hub.pid = 0x0608;
        hub.device_class = 0x09;
        hub.serial.clear();
        hub.serial_index = 0;
        hub.tty.clear();
        add(hub);
    }

    UMockdevTestbed* testbed_ = nullptr;
};

TEST_F(UsbLocatorTest, EnumerateFindsTheReceiverWithItsTty) {
    add(MockUsb{});
    std::error_code ec;
    const auto found = enumerate_usb_receivers(UsbMatch{}, ec);
    ASSERT_FALSE(ec) << ec.message();
    ASSERT_EQ(found.size(), 1U);
    EXPECT_EQ(found[0].vendor_id, 0x15A2);
    EXPECT_EQ(found[0].product_id, 0x0120);
    EXPECT_EQ(found[0].serial, "ABC123");
    EXPECT_EQ(found[0].bus, 1);
    EXPECT_EQ(found[0].port_path, "1-2");
    EXPECT_EQ(found[0].sysfs_path, "/sys/bus/usb/devices/1-2");
    EXPECT_EQ(found[0].tty, "/dev/ttyACM0");

    UsbLocator locator{UsbMatch{}};
    EXPECT_EQ(locator.find_port(ec), "/dev/ttyACM0");
    EXPECT_FALSE(ec);
    EXPECT_EQ(locator.last_found().serial, "ABC123");
}

TEST_F(UsbLocatorTest, OtherProductsAndVendorsAreIgnored) {
    add(MockUsb{});
    add(MockUsb{.port_path = "1-3", .devnum = 3, .pid = 0x0999, .serial = "P", .tty = "ttyACM1"});
    add(MockUsb{.port_path = "1-4", .devnum = 4, .vid = 0x0403, .pid = 0x0120, .tty = "ttyUSB0"});
    std::error_code ec;
    const auto found = enumerate_usb_receivers(UsbMatch{}, ec);
    ASSERT_FALSE(ec) << ec.message();
    ASSERT_EQ(found.size(), 1U);
    EXPECT_EQ(found[0].port_path, "1-2");
}

TEST_F(UsbLocatorTest, ProductIdListIsConfigurable) {
    add(MockUsb{});
    add(MockUsb{.port_path = "1-3", .devnum = 3, .pid = 0x0999, .serial = "P", .tty = "ttyACM1"});
    std::error_code ec;
    UsbMatch both;
    both.product_ids = {0x0120, 0x0999};
    const auto found = enumerate_usb_receivers(both, ec);
    ASSERT_FALSE(ec);
    ASSERT_EQ(found.size(), 2U);
    EXPECT_EQ(found[1].product_id, 0x0999);
    EXPECT_EQ(found[1].tty, "/dev/ttyACM1");

    UsbMatch only_new;
    only_new.product_ids = {0x0999};
    UsbLocator locator(only_new);
    EXPECT_EQ(locator.find_port(ec), "/dev/ttyACM1");
    EXPECT_FALSE(ec);
}

TEST_F(UsbLocatorTest, DeviceWithoutTtyIsReportedButNotChosen) {
    add(MockUsb{.port_path = "1-1", .devnum = 5, .serial = "NOTTY", .tty = ""});
    add(MockUsb{.port_path = "1-5", .devnum = 6, .serial = "WITHTTY", .tty = "ttyACM1"});
    std::error_code ec;
    const auto found = enumerate_usb_receivers(UsbMatch{}, ec);
    ASSERT_FALSE(ec);
    ASSERT_EQ(found.size(), 2U);
    EXPECT_EQ(found[0].serial, "NOTTY");
    EXPECT_TRUE(found[0].tty.empty());

    UsbLocator locator{UsbMatch{}};
    EXPECT_EQ(locator.find_port(ec), "/dev/ttyACM1");
    EXPECT_FALSE(ec);
    EXPECT_EQ(locator.last_found().port_path, "1-5");
}

TEST_F(UsbLocatorTest, OnlyATtylessReceiverMeansNotFound) {
    add(MockUsb{.tty = ""});
    UsbLocator locator{UsbMatch{}};
    std::error_code ec;
    EXPECT_EQ(locator.find_port(ec), "");
    EXPECT_EQ(ec, make_error_code(Errc::DeviceNotFound));
}

TEST_F(UsbLocatorTest, SerialFilterSelectsOneReceiver) {
    add(MockUsb{.port_path = "1-2", .devnum = 2, .serial = "AAA", .tty = "ttyACM0"});
    add(MockUsb{.port_path = "1-3", .devnum = 3, .serial = "BBB", .tty = "ttyACM1"});
    UsbMatch match;
    match.serial = "BBB";
    std::error_code ec;
    const auto found = enumerate_usb_receivers(match, ec);
    ASSERT_FALSE(ec);
    ASSERT_EQ(found.size(), 1U);
    EXPECT_EQ(found[0].serial, "BBB");

    UsbLocator locator(match);
    EXPECT_EQ(locator.find_port(ec), "/dev/ttyACM1");
    EXPECT_EQ(locator.describe(), "usb 15a2:0120 serial BBB");

    match.serial = "CCC";
    UsbLocator none(match);
    EXPECT_EQ(none.find_port(ec), "");
    EXPECT_EQ(ec, make_error_code(Errc::DeviceNotFound));
}

TEST_F(UsbLocatorTest, NoReceiverIsNotFoundWithoutALibusbError) {
    add(MockUsb{.port_path = "1-4", .devnum = 4, .vid = 0x0403, .pid = 0x6001, .tty = "ttyUSB0"});
    std::error_code ec;
    EXPECT_TRUE(enumerate_usb_receivers(UsbMatch{}, ec).empty());
    EXPECT_FALSE(ec) << ec.message();
    UsbLocator locator{UsbMatch{}};
    EXPECT_EQ(locator.find_port(ec), "");
    EXPECT_EQ(ec, make_error_code(Errc::DeviceNotFound));
}

TEST_F(UsbLocatorTest, EmptyBusIsNotFound) {
    std::error_code ec;
    EXPECT_TRUE(enumerate_usb_receivers(UsbMatch{}, ec).empty());
    EXPECT_FALSE(ec) << ec.message();
}

TEST_F(UsbLocatorTest, ResultsAreSortedByBusThenPortChain) {
    add(MockUsb{.bus = 2, .port_path = "2-1", .devnum = 2, .serial = "B2", .tty = "ttyACM2"});
    add_hub(1, "1-3", 3);
    add(MockUsb{.port_path = "1-3.4", .devnum = 4, .serial = "HUB", .tty = "ttyACM1"});
    add(MockUsb{.port_path = "1-2", .devnum = 7, .serial = "B1", .tty = "ttyACM0"});
    std::error_code ec;
    const auto found = enumerate_usb_receivers(UsbMatch{}, ec);
    ASSERT_FALSE(ec);
    ASSERT_EQ(found.size(), 3U);
    EXPECT_EQ(found[0].port_path, "1-2");
    EXPECT_EQ(found[1].port_path, "1-3.4");
    EXPECT_EQ(found[1].serial, "HUB");
    EXPECT_EQ(found[1].tty, "/dev/ttyACM1");
    EXPECT_EQ(found[2].port_path, "2-1");
    EXPECT_EQ(found[2].bus, 2);
}

TEST_F(UsbLocatorTest, MissingSysfsSerialFallsBackToTheDeviceWithoutHanging) {
    // No `serial` attribute: the locator opens the device. umockdev backs the usbfs node with a
    // plain file, so the string request fails; the scan must still finish with an empty serial.
    add(MockUsb{.serial = ""});
    std::error_code ec;
    const auto start = std::chrono::steady_clock::now();
    const auto found = enumerate_usb_receivers(UsbMatch{}, ec);
    EXPECT_LT(std::chrono::steady_clock::now() - start, 2s);
    ASSERT_FALSE(ec);
    ASSERT_EQ(found.size(), 1U);
    EXPECT_TRUE(found[0].serial.empty());
    EXPECT_EQ(found[0].tty, "/dev/ttyACM0");
}

TEST_F(UsbLocatorTest, HotplugArrivalWakesTheCaller) {
    UsbLocator locator{UsbMatch{}};
    std::atomic<int> arrivals{0};
    std::error_code ec;
    const bool enabled = locator.enable_hotplug([&arrivals] { ++arrivals; }, ec);
    ASSERT_FALSE(ec) << ec.message();
    ASSERT_TRUE(enabled) << "libusb reports no hot-plug support";

    // Other products and vendors must not wake us; the uevents are processed in order, so
    // once the matching arrival has been seen the earlier ones have been filtered.
    const std::string other_pid =
        add(MockUsb{.port_path = "1-3", .devnum = 3, .pid = 0x0999, .serial = "X", .tty = ""});
    const std::string other_vid =
        add(MockUsb{.port_path = "1-4", .devnum = 4, .vid = 0x0403, .pid = 0x6001, .tty = ""});
    const std::string ours = add(MockUsb{});
    umockdev_testbed_uevent(testbed_, other_pid.c_str(), "add");
    umockdev_testbed_uevent(testbed_, other_vid.c_str(), "add");
    umockdev_testbed_uevent(testbed_, ours.c_str(), "add");
    ASSERT_TRUE(wait_until([&] { return arrivals.load() >= 1; }, 5s));
    std::this_thread::sleep_for(200ms);  // would catch a stray callback for the other devices
    EXPECT_EQ(arrivals.load(), 1);

    EXPECT_EQ(locator.find_port(ec), "/dev/ttyACM0");

    // Removal is not an arrival.
    umockdev_testbed_uevent(testbed_, ours.c_str(), "remove");
    std::this_thread::sleep_for(200ms);
    EXPECT_EQ(arrivals.load(), 1);
}

TEST_F(UsbLocatorTest, HotplugThreadStopsPromptly) {
    std::error_code ec;
    const auto start = std::chrono::steady_clock::now();
    {
        UsbLocator locator{UsbMatch{}};
        ASSERT_TRUE(locator.enable_hotplug([] {}, ec));
        ASSERT_TRUE(locator.enable_hotplug([] {}, ec)) << "re-enabling replaces the callback";
    }
    EXPECT_LT(std::chrono::steady_clock::now() - start, 2s);
}

// --- no test bed needed -------------------------------------------------------------------

TEST(UsbLocatorDescribeTest, NamesVendorProductAndSerial) {
    UsbMatch match;
    EXPECT_EQ(UsbLocator(match).describe(), "usb 15a2:0120");
    match.serial = "ABC";
    EXPECT_EQ(UsbLocator(match).describe(), "usb 15a2:0120 serial ABC");
    match.product_ids = {0x0120, 0x0121};
    EXPECT_EQ(UsbLocator(match).describe(), "usb 15a2:0120,0121 serial ABC");
}

TEST(UsbCategoryTest, TranslatesLibusbCodes) {
    constexpr int kLibusbErrorAccess = -3;  // tests do not include libusb.h either
    constexpr int kLibusbErrorNoDevice = -4;
    const std::error_code access{kLibusbErrorAccess, usb_category()};
    EXPECT_STREQ(usb_category().name(), "libusb");
    EXPECT_NE(access.message().find("LIBUSB_ERROR_ACCESS"), std::string::npos) << access.message();
    EXPECT_EQ(access, std::errc::permission_denied);
    EXPECT_EQ((std::error_code{kLibusbErrorNoDevice, usb_category()}), std::errc::no_such_device);
    EXPECT_NE(std::error_code(-1000, usb_category()).message().find("-1000"), std::string::npos);
}

TEST(PathLocatorTest, PresentPathIsReturned) {
    const std::string path =
        (std::filesystem::temp_directory_path() / ("zstar-path-" + std::to_string(::getpid())))
            .string();
    { std::ofstream(path).put('x'); }
    PathLocator locator(path);
    std::error_code ec;
    EXPECT_EQ(locator.find_port(ec), path);
    EXPECT_FALSE(ec);
    EXPECT_EQ(locator.describe(), path);
    std::filesystem::remove(path);
}

TEST(PathLocatorTest, MissingPathIsDeviceNotFound) {
    PathLocator locator("/nonexistent/ttyACM9");
    std::error_code ec;
    EXPECT_EQ(locator.find_port(ec), "");
    EXPECT_EQ(ec, make_error_code(Errc::DeviceNotFound));
}

TEST(PathLocatorTest, DanglingSymlinkIsDeviceNotFound) {
    const auto link =
        std::filesystem::temp_directory_path() / ("zstar-link-" + std::to_string(::getpid()));
    std::filesystem::remove(link);
    std::filesystem::create_symlink("/nonexistent/ttyACM9", link);
    PathLocator locator(link.string());
    std::error_code ec;
    EXPECT_EQ(locator.find_port(ec), "");
    EXPECT_EQ(ec, make_error_code(Errc::DeviceNotFound));
    std::filesystem::remove(link);
}

}  // namespace
}  // namespace zstar::driver
