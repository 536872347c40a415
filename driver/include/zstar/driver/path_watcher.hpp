// inotify watch on the directory of a device path: a hint that the node may have (re)appeared.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <system_error>

#include "zstar/driver/asio.hpp"

namespace zstar::driver {

/// Watches the nearest existing directory above `path` for entries being created, moved in or
/// changing attributes (udev applying GROUP/MODE), and calls `on_change` on the executor.
/// Spurious calls are fine: the receiver only rescans. Failure to watch is not fatal: the
/// back-off timer still finds the device.
class PathWatcher {
public:
    PathWatcher(boost::asio::any_io_executor executor, std::function<void()> on_change);
    ~PathWatcher();
    PathWatcher(const PathWatcher&) = delete;
    PathWatcher& operator=(const PathWatcher&) = delete;

    void watch(const std::string& path, std::error_code& ec);
    void stop() noexcept;
    [[nodiscard]] std::uint64_t events() const noexcept { return events_; }
    [[nodiscard]] const std::string& watched_directory() const noexcept { return directory_; }

private:
    void arm();

    boost::asio::posix::stream_descriptor descriptor_;
    std::function<void()> on_change_;
    std::string path_;
    std::string directory_;
    int watch_ = -1;
    std::uint64_t events_ = 0;
    std::array<char, 4096> buffer_{};
};

}  // namespace zstar::driver
