// USB discovery of ZSTAR3 receivers with libusb (VID/PID, serial, hot-plug) mapped to ttys via
// sysfs.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "zstar/driver/device_locator.hpp"

namespace zstar::driver {

/// Freescale's USB vendor ID.
inline constexpr std::uint16_t kFreescaleVendorId = 0x15A2;

struct UsbMatch {
    std::uint16_t vendor_id = kFreescaleVendorId;
    /// Accepted product IDs. The ZSTAR3 stick's PID is undocumented; 0x0120 is the ZSTAR one.
    std::vector<std::uint16_t> product_ids{0x0120};
    /// Only this serial number if not empty.
    std::string serial;
    /// Root of sysfs, for tests and containers.
    std::string sysfs_root = "/sys";
};

/// Enumerates matching receivers. Errors (libusb init, enumeration) come back in `ec`
/// (usb_category()); an empty result with no error means none is plugged in.
std::vector<UsbReceiverInfo> enumerate_usb_receivers(const UsbMatch& match, std::error_code& ec);

/// `--device auto`: the first matching receiver that has a tty node (sorted by bus/port so the
/// choice is stable). Optionally watches libusb hot-plug events (where the platform has them) and
/// calls the wake-up callback on arrival, so the caller can rescan at once; data never flows here.
class UsbLocator final : public DeviceLocator {
public:
    explicit UsbLocator(UsbMatch match);
    ~UsbLocator() override;
    UsbLocator(const UsbLocator&) = delete;
    UsbLocator& operator=(const UsbLocator&) = delete;

    std::string find_port(std::error_code& ec) override;
    [[nodiscard]] std::string describe() const override;

    /// Starts hot-plug notification; `on_arrival` runs on an internal thread and must only post
    /// work to the caller's executor. Returns false (no error) where hot-plug is not supported.
    bool enable_hotplug(std::function<void()> on_arrival, std::error_code& ec);

    /// The device found by the last successful find_port().
    [[nodiscard]] const UsbReceiverInfo& last_found() const noexcept { return last_; }

private:
    struct Impl;
    UsbMatch match_;
    UsbReceiverInfo last_;
    std::unique_ptr<Impl> impl_;
};

}  // namespace zstar::driver
