// Small helpers shared by every test suite: deadline waits, temporary directories, data paths.
// No I/O library here (zstar_test_common): the suites of the sans-I/O libraries link only this.
// run_until (an Asio loop) is in asio_util.hpp.
#pragma once

#include <chrono>
#include <filesystem>
#include <functional>
#include <string>

namespace zstar::test {

/// Polls `predicate` (for state owned by other threads) every millisecond until it holds.
bool wait_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout);

/// A fresh directory under $TMPDIR, removed with its contents on destruction.
class TempDir {
public:
    TempDir();
    ~TempDir();
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }
    [[nodiscard]] std::string file(const std::string& name) const {
        return (path_ / name).string();
    }

private:
    std::filesystem::path path_;
};

/// Path of shared/ (cross-checks), or empty if it is not there.
std::string shared_dir();
/// Path of tests/data.
std::string test_data_dir();

}  // namespace zstar::test
