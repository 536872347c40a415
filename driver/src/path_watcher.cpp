// inotify-based wake-up for device nodes and links that come and go.
#include "zstar/driver/path_watcher.hpp"

#include <cerrno>
#include <filesystem>

#include <sys/inotify.h>
#include <unistd.h>

namespace zstar::driver {

PathWatcher::PathWatcher(boost::asio::any_io_executor executor, std::function<void()> on_change)
    : descriptor_(executor)
    , on_change_(std::move(on_change)) {}

PathWatcher::~PathWatcher() {
    stop();
}

void PathWatcher::watch(const std::string& path, std::error_code& ec) {
    ec.clear();
    path_ = path;
    if (!descriptor_.is_open()) {
        const int fd = ::inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
        if (fd < 0) {
            ec = {errno, std::system_category()};
            return;
        }
        descriptor_.assign(fd);
        arm();
    }
    // The device's own directory may not exist yet (/dev/serial/by-id appears with the first
    // USB serial device), so watch the nearest ancestor that does and move down on events.
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    std::error_code fs_ec;
    while (!dir.empty() && !std::filesystem::is_directory(dir, fs_ec)) {
        dir = dir.parent_path();
    }
    if (dir.empty()) {
        dir = "/";
    }
    if (dir.string() == directory_ && watch_ >= 0) {
        return;
    }
    if (watch_ >= 0) {
        static_cast<void>(::inotify_rm_watch(descriptor_.native_handle(), watch_));
        watch_ = -1;
    }
    watch_ = ::inotify_add_watch(
        descriptor_.native_handle(), dir.c_str(), IN_CREATE | IN_MOVED_TO | IN_ATTRIB);
    if (watch_ < 0) {
        ec = {errno, std::system_category()};
        directory_.clear();
        return;
    }
    directory_ = dir.string();
}

void PathWatcher::arm() {
    descriptor_.async_read_some(
        boost::asio::buffer(buffer_),
        [this](const boost::system::error_code& ec, std::size_t /*n*/) {
            if (ec) {
                return;  // closed (stop) or a broken inotify fd: the back-off timer remains
            }
            ++events_;
            std::error_code ignored;
            watch(path_, ignored);  // a new subdirectory may now exist
            if (on_change_) {
                on_change_();
            }
            arm();
        });
}

void PathWatcher::stop() noexcept {
    boost::system::error_code ignored;
    descriptor_.cancel(ignored);
    descriptor_.close(ignored);
    watch_ = -1;
    directory_.clear();
}

}  // namespace zstar::driver
