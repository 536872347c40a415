// A token bucket: what a client may ask per second, with a burst. Requests cost tokens; the
// bucket refills at `rate` tokens per second up to `capacity`. Single-threaded, no allocation.
#pragma once

#include <algorithm>
#include <chrono>

namespace zstar::daemon {

class TokenBucket {
public:
    using Clock = std::chrono::steady_clock;

    /// Starts full: a client that has just connected may send its first burst at once.
    TokenBucket(double rate, double capacity, Clock::time_point now = Clock::now())
        : rate_(rate)
        , capacity_(capacity)
        , tokens_(capacity)
        , refilled_(now) {}

    /// Takes `cost` tokens if there are that many (a cost above the capacity is charged as the
    /// capacity, so that every request is possible now and then); false leaves the bucket as
    /// it was.
    bool take(double cost, Clock::time_point now = Clock::now()) noexcept {
        refill(now);
        cost = std::min(cost, capacity_);
        if (tokens_ < cost) {
            return false;
        }
        tokens_ -= cost;
        return true;
    }

    /// True if at least `cost` tokens are there now (nothing is taken).
    bool has(double cost, Clock::time_point now = Clock::now()) noexcept {
        refill(now);
        return tokens_ >= std::min(cost, capacity_);
    }

    [[nodiscard]] double rate() const noexcept { return rate_; }
    [[nodiscard]] double capacity() const noexcept { return capacity_; }

private:
    void refill(Clock::time_point now) noexcept {
        if (now > refilled_) {
            tokens_ =
                std::min(capacity_,
                         tokens_ + rate_ * std::chrono::duration<double>(now - refilled_).count());
            refilled_ = now;
        }
    }

    double rate_;
    double capacity_;
    double tokens_;
    Clock::time_point refilled_;
};

}  // namespace zstar::daemon
