// Driver error category.
#include "zstar/driver/error.hpp"

#include <string>

namespace zstar::driver {
namespace {

class DriverCategory final : public std::error_category {
public:
    [[nodiscard]] const char* name() const noexcept override { return "zstar.driver"; }
    [[nodiscard]] std::string message(int value) const override {
        switch (static_cast<Errc>(value)) {
            case Errc::DeviceNotFound:
                return "receiver not found";
            case Errc::Disconnected:
                return "receiver disconnected";
            case Errc::Timeout:
                return "receiver did not answer";
            case Errc::HandshakeFailed:
                return "receiver handshake failed";
            case Errc::PortBusy:
                return "port is in use by another process";
            case Errc::BadCapture:
                return "malformed capture file";
            case Errc::UsbError:
                return "USB error";
        }
        return "unknown driver error";
    }
};

}  // namespace

const std::error_category& error_category() noexcept {
    static const DriverCategory kCategory;
    return kCategory;
}

std::error_code make_error_code(Errc e) noexcept {
    return {static_cast<int>(e), error_category()};
}

}  // namespace zstar::driver
