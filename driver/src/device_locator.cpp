// PathLocator: a fixed device path, present when the node (or the symlink's target) exists.
#include "zstar/driver/device_locator.hpp"

#include <filesystem>

#include "zstar/driver/error.hpp"

namespace zstar::driver {

std::string PathLocator::find_port(std::error_code& ec) {
    ec.clear();
    if (path_.empty()) {
        ec = make_error_code(Errc::DeviceNotFound);
        return {};
    }
    // status() follows symlinks, so a /dev/serial/by-id link left dangling by an unplug counts
    // as absent. Other failures (EACCES on a parent directory) are reported as they are: they
    // need a different fix than "plug the receiver in".
    std::error_code status_ec;
    const std::filesystem::file_status st = std::filesystem::status(path_, status_ec);
    if (st.type() == std::filesystem::file_type::not_found) {
        ec = make_error_code(Errc::DeviceNotFound);
        return {};
    }
    if (status_ec) {
        ec = status_ec;
        return {};
    }
    return path_;
}

}  // namespace zstar::driver
