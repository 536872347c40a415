// USB discovery stub for builds without libusb (-DZSTAR_WITH_LIBUSB=OFF): explicit paths only.
#include <array>
#include <cstdio>
#include <string>
#include <utility>

#include "zstar/driver/error.hpp"
#include "zstar/driver/usb_locator.hpp"

namespace zstar::driver {
namespace {

/// Same numbering as libusb's enum libusb_error, so codes stored or logged elsewhere read the
/// same in both builds; the messages are plain because there is no libusb_strerror.
class UsbCategory final : public std::error_category {
public:
    [[nodiscard]] const char* name() const noexcept override { return "libusb"; }
    [[nodiscard]] std::string message(int value) const override {
        switch (value) {
            case 0:
                return "success";
            case -1:
                return "input/output error";
            case -2:
                return "invalid parameter";
            case -3:
                return "access denied (insufficient permissions)";
            case -4:
                return "no such device (it may have been disconnected)";
            case -5:
                return "entity not found";
            case -6:
                return "resource busy";
            case -7:
                return "operation timed out";
            case -8:
                return "overflow";
            case -9:
                return "pipe error";
            case -10:
                return "system call interrupted";
            case -11:
                return "insufficient memory";
            case -12:
                return "operation not supported (built without libusb)";
            case -99:
                return "other error";
            default:
                return "unknown libusb error " + std::to_string(value);
        }
    }
};

}  // namespace

const std::error_category& usb_category() noexcept {
    static const UsbCategory category;
    return category;
}

std::vector<UsbReceiverInfo> enumerate_usb_receivers(const UsbMatch& /*match*/,
                                                     std::error_code& ec) {
    // Errc::UsbError; describe() says why ("built without libusb").
    ec = make_error_code(Errc::UsbError);
    return {};
}

struct UsbLocator::Impl {};

UsbLocator::UsbLocator(UsbMatch match)
    : match_(std::move(match))
    , impl_(std::make_unique<Impl>()) {}

UsbLocator::~UsbLocator() = default;

std::string UsbLocator::find_port(std::error_code& ec) {
    (void)enumerate_usb_receivers(match_, ec);
    return {};
}

std::string UsbLocator::describe() const {
    std::array<char, 8> hex{};
    std::snprintf(hex.data(), hex.size(), "%04x", static_cast<unsigned>(match_.vendor_id));
    return "usb " + std::string(hex.data()) + " (built without libusb)";
}

bool UsbLocator::enable_hotplug(std::function<void()> /*on_arrival*/, std::error_code& ec) {
    ec.clear();
    return false;
}

}  // namespace zstar::driver
