// Rate-limited logging for what clients and devices can make happen at any rate (refused
// connections, bad input): at most one line per interval, the rest counted and summarised in
// the next line that is let through.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <utility>

#include <fmt/format.h>

namespace zstar::daemon {

class LogLimiter {
public:
    using Clock = std::chrono::steady_clock;

    explicit LogLimiter(std::chrono::milliseconds interval = std::chrono::seconds(1))
        : interval_(interval) {}

    /// True if a line may be logged now; `suppressed` is how many were skipped before it.
    bool allow(std::uint64_t& suppressed) {
        const auto now = Clock::now();
        if (logged_ && now - last_ < interval_) {
            ++suppressed_;
            return false;
        }
        last_ = now;
        logged_ = true;
        suppressed = std::exchange(suppressed_, 0);
        return true;
    }

    /// " [N similar suppressed]" for a line that follows suppressed ones, else "".
    static std::string suffix(std::uint64_t suppressed) {
        return suppressed != 0 ? fmt::format(" [{} similar suppressed]", suppressed) : "";
    }

private:
    std::chrono::milliseconds interval_;
    Clock::time_point last_{};
    bool logged_ = false;
    std::uint64_t suppressed_ = 0;
};

}  // namespace zstar::daemon
