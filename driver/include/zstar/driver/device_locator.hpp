// Finds which tty node the receiver is on: a fixed path, or USB discovery (usb_locator.hpp).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

namespace zstar::driver {

/// A ZSTAR3 receiver seen on the USB bus.
struct UsbReceiverInfo {
    std::uint16_t vendor_id = 0;
    std::uint16_t product_id = 0;
    std::string serial;  ///< iSerialNumber string, empty if the device has none
    std::uint8_t bus = 0;
    std::string port_path;   ///< "1-2.3": bus number and port chain, as in sysfs
    std::string sysfs_path;  ///< /sys/bus/usb/devices/<port_path>
    std::string tty;         ///< "/dev/ttyACM0", empty if no tty node was found
};

/// Resolves the tty to open. Called each time the receiver (re)connects.
class DeviceLocator {
public:
    virtual ~DeviceLocator() = default;
    /// The path to open, or an empty string with `ec` set (Errc::DeviceNotFound when absent).
    virtual std::string find_port(std::error_code& ec) = 0;
    /// Human-readable description for logs ("/dev/zstar3", "usb 15a2:0120 serial ABC").
    [[nodiscard]] virtual std::string describe() const = 0;
};

/// An explicit path (ideally a /dev/serial/by-id link); present when the node exists.
class PathLocator final : public DeviceLocator {
public:
    explicit PathLocator(std::string path)
        : path_(std::move(path)) {}
    std::string find_port(std::error_code& ec) override;
    [[nodiscard]] std::string describe() const override { return path_; }
    [[nodiscard]] const std::string& path() const noexcept { return path_; }

private:
    std::string path_;
};

}  // namespace zstar::driver
