// The window's statistics are recomputed from the ring buffer on each reading (120 readings,
// trivial at 120 Hz) rather than kept as running sums, which lose precision at 1 g +- 1 mg.
#include "stillness.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace zstar::ctl {

StillnessDetector::StillnessDetector(std::size_t window_samples, double threshold_g)
    : window_(window_samples, Eigen::Vector3d::Zero())
    , threshold_g_(threshold_g) {
    if (window_samples < 2 || !(threshold_g > 0.0)) {
        throw std::invalid_argument(
            "StillnessDetector: needs a window of >= 2 and a threshold > 0");
    }
}

bool StillnessDetector::push(const Eigen::Vector3d& reading_g) {
    window_[next_] = reading_g;
    next_ = (next_ + 1) % window_.size();
    count_ = std::min(count_ + 1, window_.size());
    if (!full()) {
        still_ = false;
        max_stddev_g_ = 0.0;
        return false;
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& r : window_) {
        mean += r;
    }
    mean /= static_cast<double>(window_.size());
    Eigen::Vector3d var = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& r : window_) {
        var += (r - mean).cwiseAbs2();
    }
    var /= static_cast<double>(window_.size() - 1);
    max_stddev_g_ = std::sqrt(var.maxCoeff());
    still_ = reading_g.allFinite() && max_stddev_g_ < threshold_g_;
    return still_;
}

void StillnessDetector::reset() noexcept {
    next_ = 0;
    count_ = 0;
    still_ = false;
    max_stddev_g_ = 0.0;
}

PoseAverager::PoseAverager(std::size_t window_samples,
                           double threshold_g,
                           std::size_t average_samples)
    : detector_(window_samples, threshold_g)
    , average_samples_(std::max<std::size_t>(1, average_samples)) {}

PoseAverager::State PoseAverager::push(const Eigen::Vector3d& reading_g) {
    if (done_) {
        return State::Done;
    }
    if (!detector_.push(reading_g)) {
        if (n_ > 0) {
            sum_.setZero();
            sum_sq_.setZero();
            n_ = 0;
            return State::Moved;
        }
        return State::Settling;
    }
    sum_ += reading_g;
    sum_sq_ += reading_g.cwiseAbs2();
    ++n_;
    if (n_ >= average_samples_) {
        done_ = true;
        return State::Done;
    }
    return State::Averaging;
}

double PoseAverager::progress() const noexcept {
    return std::min(1.0, static_cast<double>(n_) / static_cast<double>(average_samples_));
}

Eigen::Vector3d PoseAverager::mean() const {
    return n_ > 0 ? Eigen::Vector3d(sum_ / static_cast<double>(n_)) : Eigen::Vector3d::Zero();
}

double PoseAverager::noise_g() const {
    if (n_ < 2) {
        return 0.0;
    }
    const double n = static_cast<double>(n_);
    const Eigen::Vector3d var = ((sum_sq_ - sum_.cwiseAbs2() / n) / (n - 1.0)).cwiseMax(0.0);
    return std::sqrt(var.maxCoeff());
}

}  // namespace zstar::ctl
