// USB devices for a umockdev test bed (an emulated sysfs, /dev and udev): a receiver, a hub or any
// other device, described in umockdev-record's text format. Shared by the suites that run under
// umockdev-wrapper (USB discovery in the driver, the probe's Find step).
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <umockdev.h>

#include <gtest/gtest.h>

namespace zstar::test {

/// umockdev-wrapper preloads libumockdev-preload, which redirects /sys, /dev and udev into the
/// test bed. Without it, libusb would see the host's real bus, so the tests skip. (In umockdev
/// 0.17.16, umockdev_in_mock_environment() reports false under umockdev-wrapper, so look at
/// LD_PRELOAD too.)
inline bool under_umockdev() {
    const char* preload = std::getenv("LD_PRELOAD");
    return umockdev_in_mock_environment() != 0 ||
           (preload != nullptr && std::strstr(preload, "libumockdev-preload") != nullptr);
}

struct MockUsb {
    std::uint8_t bus = 1;
    std::string port_path = "1-2";  ///< sysfs name; "1-3.4" sits behind the hub "1-3"
    std::uint8_t devnum = 2;
    std::uint16_t vid = 0x15A2;  ///< Freescale
    std::uint16_t pid = 0x0120;
    std::uint8_t device_class = 0x02;  ///< CDC; 0x09 for a hub
    std::string serial = "ABC123";     ///< sysfs `serial` attribute; empty: none
    std::uint8_t serial_index = 3;     ///< iSerialNumber in the descriptor
    std::string tty = "ttyACM0";       ///< empty: no interface and no tty child
};

inline std::string hex_byte(unsigned v) {
    std::array<char, 3> buf{};
    std::snprintf(buf.data(), buf.size(), "%02X", v & 0xFFU);
    return buf.data();
}

/// Device descriptor (18 bytes) plus a minimal configuration descriptor, as the kernel exposes
/// them in the sysfs `descriptors` attribute (multi-byte fields little-endian, as on the wire).
inline std::string descriptors_hex(const MockUsb& d) {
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

inline std::string three_digits(unsigned v) {
    std::array<char, 8> buf{};
    std::snprintf(buf.data(), buf.size(), "%03u", v);
    return buf.data();
}

/// The parent chain in sysfs: usbN, then one directory per hub level ("1-3" for "1-3.4").
inline std::string device_syspath(const MockUsb& d) {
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
inline std::string describe_device(const MockUsb& d) {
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

/// Adds the device (and, if it has one, its interface and tty) to `testbed`; returns its syspath.
inline std::string add_mock_usb(UMockdevTestbed* testbed, const MockUsb& d) {
    GError* error = nullptr;
    const std::string text = describe_device(d);
    if (umockdev_testbed_add_from_string(testbed, text.c_str(), &error) == 0) {
        ADD_FAILURE() << "umockdev rejected the device: " << error->message << "\n" << text;
        g_error_free(error);
    }
    return "/sys" + device_syspath(d);
}

/// A test whose /sys and /dev are a fresh umockdev test bed (skipped outside umockdev-wrapper,
/// which ctest runs these suites under).
class UmockdevTest : public ::testing::Test {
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

    UMockdevTestbed* testbed_ = nullptr;
};

}  // namespace zstar::test
