// Driver error codes (runtime I/O and session failures), composable with std::error_code.
#pragma once

#include <system_error>

namespace zstar::driver {

enum class Errc {
    DeviceNotFound = 1,  ///< no receiver present (path missing, no USB match)
    Disconnected,        ///< end of file, EIO, hang-up or ENODEV on the port
    Timeout,             ///< a command got no reply after all retries
    HandshakeFailed,     ///< the receiver answered, but not as the protocol says
    PortBusy,            ///< another process holds the port (TIOCEXCL/flock)
    BadCapture,          ///< a capture file is malformed
    UsbError,            ///< libusb failed (see usb_category() for details)
};

const std::error_category& error_category() noexcept;
std::error_code make_error_code(Errc e) noexcept;

/// libusb return codes, translated in one place (usb_locator.cpp).
const std::error_category& usb_category() noexcept;

}  // namespace zstar::driver

template <>
struct std::is_error_code_enum<zstar::driver::Errc> : std::true_type {};
