// Test helpers.
#include "test_util.hpp"

#include <cstdlib>
#include <stdexcept>
#include <thread>

#include <unistd.h>

namespace zstar::test {

bool wait_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!predicate()) {
        if (std::chrono::steady_clock::now() >= deadline) {
            return predicate();
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return true;
}

TempDir::TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string templ = std::string(base != nullptr ? base : "/tmp") + "/zstar-test-XXXXXX";
    if (::mkdtemp(templ.data()) == nullptr) {
        throw std::runtime_error("mkdtemp failed");
    }
    path_ = templ;
}

TempDir::~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
}

std::string shared_dir() {
    if (const char* env = std::getenv("ZSTAR_SHARED_DIR")) {
        return env;
    }
    std::error_code ec;
    const std::filesystem::path dir(ZSTAR_SHARED_DIR);
    return std::filesystem::is_directory(dir, ec) ? std::filesystem::canonical(dir, ec).string()
                                                  : "";
}

std::string test_data_dir() {
    return ZSTAR_TEST_DATA_DIR;
}

}  // namespace zstar::test
