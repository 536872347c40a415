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

#include "umockdev_devices.hpp"

namespace zstar::driver {
namespace {

using namespace std::chrono_literals;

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

using test::MockUsb;

class UsbLocatorTest : public test::UmockdevTest {
protected:
    /// Adds the device (and, if it has one, its interface and tty); returns its syspath.
    std::string add(const MockUsb& d) { return test::add_mock_usb(testbed_, d); }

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
