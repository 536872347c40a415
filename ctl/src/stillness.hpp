// Static-pose measurement for calibration: a sliding-window stillness test and the averaging of
// still readings (docs/algorithm.md B.8: at least 2 s of still data per pose).
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace zstar::ctl {

/// Still when the window holds `window_samples` readings and the standard deviation of every
/// axis over them is below `threshold_g`. Readings in g; one per sample, in order.
class StillnessDetector {
public:
    /// Preconditions: window_samples >= 2, threshold_g > 0.
    StillnessDetector(std::size_t window_samples, double threshold_g);

    /// Adds a reading; returns is_still() after it.
    bool push(const Eigen::Vector3d& reading_g);
    [[nodiscard]] bool is_still() const noexcept { return still_; }
    [[nodiscard]] bool full() const noexcept { return count_ == window_.size(); }
    /// The largest per-axis standard deviation over the window (g); 0 until it is full.
    [[nodiscard]] double max_stddev_g() const noexcept { return max_stddev_g_; }
    void reset() noexcept;

private:
    std::vector<Eigen::Vector3d> window_;  ///< ring buffer
    std::size_t next_ = 0;
    std::size_t count_ = 0;
    double threshold_g_;
    double max_stddev_g_ = 0;
    bool still_ = false;
};

/// One pose: waits for a still window, then averages the readings that follow while the
/// window stays still. Motion during the averaging throws the partial average away (Moved) and
/// the wait starts again.
class PoseAverager {
public:
    enum class State {
        Settling,   ///< waiting for a full, still window
        Averaging,  ///< accumulating still readings
        Moved,      ///< this reading broke an average in progress (reported once per break)
        Done,       ///< `average_samples` still readings collected; mean() is the pose
    };

    PoseAverager(std::size_t window_samples, double threshold_g, std::size_t average_samples);

    /// Adds a reading (g). After Done, further readings are ignored and Done is returned.
    State push(const Eigen::Vector3d& reading_g);
    /// Fraction of the averaging done, 0..1.
    [[nodiscard]] double progress() const noexcept;
    /// Mean of the still readings so far (g).
    [[nodiscard]] Eigen::Vector3d mean() const;
    /// Largest per-axis standard deviation of the averaged readings (g).
    [[nodiscard]] double noise_g() const;
    [[nodiscard]] const StillnessDetector& detector() const noexcept { return detector_; }

private:
    StillnessDetector detector_;
    std::size_t average_samples_;
    Eigen::Vector3d sum_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d sum_sq_ = Eigen::Vector3d::Zero();
    std::size_t n_ = 0;
    bool done_ = false;
};

}  // namespace zstar::ctl
