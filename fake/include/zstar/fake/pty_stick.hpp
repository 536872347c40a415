// The fake receiver on a real pseudo-terminal, with pacing and fault injection (zstar-fake).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "zstar/fake/fault_injector.hpp"
#include "zstar/fake/stick_emulator.hpp"

namespace zstar::fake {

enum class Pacing : std::uint8_t {
    RealTime,  ///< one radio period every 33.33 ms of wall time
    Fast,      ///< as fast as the reader drains the pty
};

struct PtyStickOptions {
    StickConfig stick;
    Pacing pacing = Pacing::RealTime;
    Faults faults;
    std::string link;  ///< symlink to the slave path, recreated on replug ("" = none)
    /// Replay mode: burst payload streamed verbatim, one '['-chunk per period (see
    /// StickEmulator::set_burst_bytes); the SampleSource then only serves V/v (it may be empty).
    std::optional<std::vector<std::uint8_t>> burst_bytes;
    /// Bound of the outbound queue. Fast: periods are generated only while less than this is
    /// queued. RealTime: frames of a period that finds the queue fuller than this are dropped
    /// (counted in frames_dropped), as a real stick's FIFO overflows when the host stops reading.
    std::size_t max_queue_bytes = 16384;
    /// Every reply is written this long after its command was read (the frames behind it wait
    /// too): a receiver, or a host, slow to answer. 0: at once.
    std::chrono::milliseconds reply_delay{0};
};

/// Runs a StickEmulator on its own thread behind a pty master. The slave end is what a driver
/// opens. All methods are thread-safe; none blocks for longer than its documented wait.
///
/// The fake keeps its own slave fd open for the lifetime of each plug (it never reads from it):
/// the pty therefore never hangs up while the driver has the slave closed (a real stick does not
/// care whether the host has the port open), and FIONREAD on that fd tells unplug() whether the
/// reader has drained. Host bytes are read and answered whenever they arrive.
class PtyStick {
public:
    PtyStick(PtyStickOptions options, SampleSource source);
    ~PtyStick();  ///< stops the thread, closes the master, removes the link
    PtyStick(const PtyStick&) = delete;
    PtyStick& operator=(const PtyStick&) = delete;

    /// Opens the pty (raw mode on the slave) and starts the thread. Throws std::system_error.
    void start();
    void stop() noexcept;

    /// The current slave path (/dev/pts/N); changes on replug.
    [[nodiscard]] std::string slave_path() const;
    /// The link if one was configured, else the slave path: what a driver should open.
    [[nodiscard]] std::string device_path() const;

    /// Simulated unplug: waits (up to `drain_timeout`) until the reader has drained what was
    /// written, then closes the master (the reader sees EIO) and removes the link.
    void unplug(std::chrono::milliseconds drain_timeout = std::chrono::milliseconds(2000));
    /// Simulated replug: a new pty (new slave path), the link moved to it, a fresh emulator state
    /// (a real stick restarts on power-up).
    void replug();
    /// The host's DTR line (Dialect::needs_dtr), set by the test: a pty carries no modem lines,
    /// so a host's TIOCMBIS cannot reach the fake; a test hooks it here instead.
    void set_dtr(bool asserted);
    /// Stops sending anything (frames and replies) until resumed.
    void set_stalled(bool stalled);
    /// Writes raw bytes into the stream at the next opportunity.
    void inject(std::vector<std::uint8_t> bytes);
    void set_faults(const Faults& faults);

    /// Blocks until burst mode is on or the timeout passes; true if bursting.
    bool wait_bursting(std::chrono::milliseconds timeout) const;
    /// Blocks until the source is exhausted and every byte was read by the peer.
    bool wait_finished(std::chrono::milliseconds timeout) const;

    [[nodiscard]] std::uint64_t frames_sent() const;
    [[nodiscard]] std::uint64_t frames_dropped() const;
    [[nodiscard]] std::uint64_t plug_count() const;              ///< 1 after start, +1 per replug
    [[nodiscard]] std::vector<std::uint8_t> host_bytes() const;  ///< across all plugs
    [[nodiscard]] std::uint64_t forbidden_commands() const;

    [[nodiscard]] bool is_plugged() const;
    [[nodiscard]] bool is_stalled() const;
    [[nodiscard]] bool bursting() const;
    [[nodiscard]] bool mode16() const;
    [[nodiscard]] std::uint64_t frames_truncated() const;
    /// Times the worker thread returned from ppoll() (to check that it never busy-loops).
    [[nodiscard]] std::uint64_t wakeups() const;
    /// Bytes queued but not yet written to the master.
    [[nodiscard]] std::size_t queued_bytes() const;
    /// Bytes written that the reader has not read yet and could: the kernel has moved them
    /// from the master to the slave's line discipline (FIONREAD on the slave; 0 if unplugged).
    /// Bytes written but still in the pty's flip buffer, which a kernel worker empties, are not
    /// counted: until then the reader's poll does not see them.
    [[nodiscard]] std::size_t readable_bytes() const;

    /// How far the worker fell behind the radio schedule (RealTime pacing).
    struct Lateness {
        std::chrono::steady_clock::time_point at{};  ///< when the late period was produced
        std::chrono::nanoseconds late{0};            ///< after its scheduled time
    };
    /// The worst lateness since the previous call, then forgotten. A period produced late is
    /// the worker thread not running on time (a loaded host): the reader cannot be blamed for
    /// the gap it makes, and a benchmark subtracts it (bench/soak.cpp).
    [[nodiscard]] Lateness take_lateness();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace zstar::fake
