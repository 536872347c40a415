// PtyStick: a StickEmulator behind a real pseudo-terminal, on one worker thread driven by ppoll().
//
// Threading: every field of Impl is guarded by `mutex`. The worker holds the mutex except while
// it sits in ppoll(); callers wake it through an eventfd. Only the worker closes the master (it
// may be polling on it); replug() installs a new pty only while unplugged, when the worker is not
// polling any master.
#include "zstar/fake/pty_stick.hpp"

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <system_error>
#include <thread>
#include <utility>

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <sys/eventfd.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

namespace zstar::fake {

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::nanoseconds;

/// 33.333 ms as an exact ratio: period k starts at start + k * 100 ms / 3 (no drift).
constexpr std::int64_t kThreePeriodsNs = 100'000'000;
/// After a read/write error on the master (not expected while our slave fd is open), do not
/// touch the master again for this long, so that a permanent error cannot spin the thread.
constexpr auto kErrorBackoff = std::chrono::milliseconds(50);
/// unplug(): how often the drain is checked, and how long it must stay drained.
constexpr auto kDrainCheck = std::chrono::milliseconds(5);
/// Fast pacing: a period that produced nothing (no enabled sensor) waits one real period.
constexpr auto kRealPeriod = nanoseconds(kThreePeriodsNs / 3);
/// RealTime: if the schedule is more than this late (process suspended), skip instead of bursting.
constexpr auto kMaxCatchUp = std::chrono::seconds(1);

[[noreturn]] void throw_errno(const std::string& what) {
    throw std::system_error(errno, std::generic_category(), what);
}

void close_fd(int& fd) noexcept {
    if (fd >= 0) {
        ::close(fd);
        fd = -1;
    }
}

struct Pty {
    int master = -1;
    int slave = -1;
    std::string path;
};

Pty open_pty() {
    Pty pty;
    if (::openpty(&pty.master, &pty.slave, nullptr, nullptr, nullptr) != 0) {
        throw_errno("openpty");
    }
    auto fail = [&pty](const std::string& what) {
        const int saved = errno;
        close_fd(pty.master);
        close_fd(pty.slave);
        errno = saved;
        throw_errno(what);
    };
    if (::fcntl(pty.master, F_SETFD, FD_CLOEXEC) != 0 ||
        ::fcntl(pty.slave, F_SETFD, FD_CLOEXEC) != 0) {
        fail("fcntl(FD_CLOEXEC)");
    }
    const int flags = ::fcntl(pty.master, F_GETFL);
    if (flags < 0 || ::fcntl(pty.master, F_SETFL, flags | O_NONBLOCK) != 0) {
        fail("fcntl(O_NONBLOCK) on the pty master");
    }
    termios tio{};
    if (::tcgetattr(pty.slave, &tio) != 0) {
        fail("tcgetattr on the pty slave");
    }
    ::cfmakeraw(&tio);
    tio.c_cflag |= CLOCAL | CREAD;
    if (::tcsetattr(pty.slave, TCSANOW, &tio) != 0) {
        fail("tcsetattr on the pty slave");
    }
    char name[128] = {};
    if (::ptsname_r(pty.master, name, sizeof name) != 0) {
        fail("ptsname_r");
    }
    pty.path = name;
    return pty;
}

/// Points `link` at `target` atomically (a temporary symlink renamed over it).
void publish_link(const std::string& link, const std::string& target) {
    const std::string temp = link + ".tmp." + std::to_string(::getpid());
    ::unlink(temp.c_str());
    if (::symlink(target.c_str(), temp.c_str()) != 0) {
        throw_errno("symlink " + temp + " -> " + target);
    }
    if (::rename(temp.c_str(), link.c_str()) != 0) {
        const int saved = errno;
        ::unlink(temp.c_str());
        errno = saved;
        throw_errno("rename " + temp + " -> " + link);
    }
}

timespec to_timespec(nanoseconds ns) noexcept {
    ns = std::max(ns, nanoseconds(0));
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(ns.count() / 1'000'000'000);
    ts.tv_nsec = static_cast<long>(ns.count() % 1'000'000'000);
    return ts;
}

}  // namespace

struct PtyStick::Impl {
    struct Chunk {
        std::vector<std::uint8_t> bytes;
        std::size_t offset = 0;
        bool frame = false;  ///< counts in frames_sent once fully written
        /// Not written before this (a reply held back by PtyStickOptions::reply_delay); the
        /// chunks behind it wait too, as bytes on a serial line keep their order.
        Clock::time_point due{};
    };

    Impl(PtyStickOptions opts, SampleSource source)
        : options(std::move(opts))
        , emulator(options.stick, std::move(source))
        , injector(options.faults) {
        if (options.burst_bytes) {
            emulator.set_burst_bytes(std::move(*options.burst_bytes));
            options.burst_bytes.reset();
        }
    }

    PtyStickOptions options;
    mutable std::mutex mutex;
    mutable std::condition_variable cv;
    StickEmulator emulator;
    std::thread worker;
    int wake_fd = -1;

    Pty pty;
    /// The previous plug's slave fd (hung up), kept until the next pty exists so that the
    /// kernel cannot hand out the same /dev/pts/N again: a replug always changes the path, as
    /// cdc-acm renumbers a device whose old node is still open.
    int retired_slave = -1;
    bool plugged = false;
    bool started = false;
    bool stopping = false;
    bool stalled = false;
    bool unplug_requested = false;
    Clock::time_point unplug_deadline{};
    std::optional<Clock::time_point> drained_since;

    std::deque<Chunk> queue;
    std::size_t queued = 0;

    bool schedule_active = false;
    Clock::time_point schedule_start{};
    std::uint64_t period_index = 0;
    Clock::time_point fast_idle_until{};
    Clock::time_point next_drip{};
    Clock::time_point io_backoff_until{};

    FaultInjector injector;

    std::uint64_t frames_sent = 0;
    PtyStick::Lateness lateness;  ///< the worst since take_lateness()
    std::uint64_t plug_count = 0;
    std::uint64_t wakeups = 0;

    void wake() const noexcept {
        const std::uint64_t one = 1;
        if (wake_fd >= 0) {
            [[maybe_unused]] const ssize_t n = ::write(wake_fd, &one, sizeof one);
        }
    }

    [[nodiscard]] Clock::time_point deadline(std::uint64_t index) const noexcept {
        return schedule_start +
               nanoseconds(static_cast<std::int64_t>(index / 3) * kThreePeriodsNs +
                           static_cast<std::int64_t>(index % 3) * kThreePeriodsNs / 3);
    }

    /// Bytes the peer has not read yet from the slave side (0 if unplugged).
    [[nodiscard]] int unread() const noexcept {
        int n = 0;
        if (pty.slave < 0 || ::ioctl(pty.slave, FIONREAD, &n) != 0) {
            return 0;
        }
        return n;
    }

    [[nodiscard]] bool active() const noexcept {
        return emulator.has_pending_async() || (emulator.bursting() && !emulator.exhausted());
    }

    void enqueue(std::vector<std::uint8_t> bytes, bool frame, Clock::time_point due = {}) {
        if (bytes.empty()) {
            return;
        }
        queued += bytes.size();
        queue.push_back(Chunk{std::move(bytes), 0, frame, due});
    }

    /// One radio period through the fault injector into the queue. False if nothing came out.
    bool produce_period() {
        std::optional<std::vector<std::uint8_t>> period = emulator.next_period();
        cv.notify_all();  // exhaustion is observable through wait_finished()
        if (!period || period->empty()) {
            return false;
        }
        for (OutputChunk& chunk : injector.apply(*period, queued > options.max_queue_bytes)) {
            enqueue(std::move(chunk.bytes), chunk.frame);
        }
        return true;
    }

    void generate(Clock::time_point now) {
        if (!active()) {
            schedule_active = false;
            return;
        }
        if (options.pacing == Pacing::Fast) {
            if (now < fast_idle_until) {
                return;
            }
            for (int i = 0; i < 64 && queued < options.max_queue_bytes && active(); ++i) {
                if (!produce_period()) {
                    fast_idle_until = now + kRealPeriod;
                    break;
                }
            }
            return;
        }
        if (!schedule_active) {
            schedule_active = true;
            schedule_start = now;
            period_index = 1;
        }
        if (const nanoseconds late = now - deadline(period_index); late > lateness.late) {
            lateness = {now, late};
        }
        if (now - deadline(period_index) > kMaxCatchUp) {
            skip_missed(now);
        }
        while (deadline(period_index) <= now && active()) {
            produce_period();
            ++period_index;
        }
    }

    /// RealTime: the periods whose time has passed are lost (stall, suspended process).
    void skip_missed(Clock::time_point now) {
        if (!schedule_active || options.pacing != Pacing::RealTime) {
            return;
        }
        std::uint64_t missed = 0;
        while (deadline(period_index + missed) <= now) {
            ++missed;
        }
        if (emulator.bursting()) {
            emulator.skip_periods(missed);
        }
        period_index += missed;
    }

    void read_host(Clock::time_point now) {
        std::uint8_t buf[4096];
        for (int i = 0; i < 16; ++i) {
            const ssize_t n = ::read(pty.master, buf, sizeof buf);
            if (n > 0) {
                std::vector<std::uint8_t> reply = emulator.on_host_bytes(
                    std::span<const std::uint8_t>(buf, static_cast<std::size_t>(n)));
                if (!stalled) {
                    enqueue(std::move(reply), false, now + options.reply_delay);
                }
                if (static_cast<std::size_t>(n) < sizeof buf) {
                    break;
                }
                continue;
            }
            if (n < 0 && errno == EINTR) {
                continue;
            }
            if (n < 0 && errno == EAGAIN) {
                break;
            }
            // 0 or EIO: no slave open (cannot happen while our slave fd is open). Back off.
            io_backoff_until = now + kErrorBackoff;
            break;
        }
    }

    void write_out(Clock::time_point now) {
        while (!queue.empty() && queue.front().due <= now) {
            Chunk& chunk = queue.front();
            const std::size_t len =
                injector.faults().slow_drip ? 1 : chunk.bytes.size() - chunk.offset;
            const ssize_t n = ::write(pty.master, chunk.bytes.data() + chunk.offset, len);
            if (n < 0) {
                if (errno == EINTR) {
                    continue;
                }
                if (errno != EAGAIN) {
                    io_backoff_until = now + kErrorBackoff;  // EIO: peer gone; keep running
                }
                return;
            }
            const auto written = static_cast<std::size_t>(n);
            chunk.offset += written;
            queued -= written;
            if (chunk.offset == chunk.bytes.size()) {
                if (chunk.frame) {
                    ++frames_sent;
                }
                queue.pop_front();
            }
            if (injector.faults().slow_drip) {
                next_drip = now + injector.faults().drip_interval;
                return;
            }
        }
    }

    void close_pty() {
        close_fd(pty.master);  // the host's fds are hung up now (read gives EIO)
        close_fd(retired_slave);
        retired_slave = std::exchange(pty.slave, -1);
        if (!options.link.empty()) {
            ::unlink(options.link.c_str());
        }
        plugged = false;
        unplug_requested = false;
        drained_since.reset();
        schedule_active = false;
        queue.clear();
        queued = 0;
        cv.notify_all();
    }

    void check_unplug(Clock::time_point now) {
        if (!unplug_requested) {
            return;
        }
        const bool drained = (stalled || queue.empty()) && unread() == 0;
        if (!drained) {
            drained_since.reset();
        } else if (!drained_since) {
            drained_since = now;
        }
        // Drained twice, kDrainCheck apart: bytes written just before may still have been in
        // the pty's flip buffer (not yet counted by FIONREAD) at the first check.
        if ((drained_since && now - *drained_since >= kDrainCheck) || now >= unplug_deadline) {
            close_pty();
        }
    }

    void run() {
        std::unique_lock<std::mutex> lock(mutex);
        while (!stopping) {
            Clock::time_point now = Clock::now();
            check_unplug(now);
            if (plugged && !stalled && !unplug_requested) {
                generate(now);
            }

            std::optional<nanoseconds> timeout;
            auto at_most = [&timeout, &now](Clock::time_point when) {
                const nanoseconds wait = std::max(nanoseconds(0), when - now);
                timeout = timeout ? std::min(*timeout, wait) : wait;
            };
            pollfd fds[2] = {{wake_fd, POLLIN, 0}, {-1, 0, 0}};
            nfds_t count = 1;
            if (plugged) {
                short events = 0;
                if (now >= io_backoff_until) {
                    events |= POLLIN;
                    bool want_write = !queue.empty() && !stalled;
                    if (want_write && injector.faults().slow_drip && now < next_drip) {
                        want_write = false;
                        at_most(next_drip);
                    }
                    if (want_write && queue.front().due > now) {
                        want_write = false;  // a reply held back (reply_delay)
                        at_most(queue.front().due);
                    }
                    if (want_write) {
                        events |= POLLOUT;
                    }
                } else {
                    at_most(io_backoff_until);
                }
                fds[1] = {pty.master, events, 0};
                count = 2;
                if (unplug_requested) {
                    at_most(std::min(now + kDrainCheck, unplug_deadline));
                } else if (!stalled && active()) {
                    if (options.pacing == Pacing::RealTime && schedule_active) {
                        at_most(deadline(period_index));
                    } else if (options.pacing == Pacing::Fast && now < fast_idle_until) {
                        at_most(fast_idle_until);
                    }
                }
            }
            timespec ts{};
            if (timeout) {
                ts = to_timespec(*timeout);
            }
            lock.unlock();
            const int ready = ::ppoll(fds, count, timeout ? &ts : nullptr, nullptr);
            lock.lock();
            ++wakeups;
            if (ready <= 0) {
                continue;
            }
            now = Clock::now();
            if ((fds[0].revents & POLLIN) != 0) {
                std::uint64_t value = 0;
                [[maybe_unused]] const ssize_t n = ::read(wake_fd, &value, sizeof value);
            }
            if (count == 2 && plugged && fds[1].fd == pty.master) {
                if ((fds[1].revents & (POLLIN | POLLHUP | POLLERR)) != 0) {
                    read_host(now);
                    cv.notify_all();  // wait_bursting()
                }
                if ((fds[1].revents & POLLOUT) != 0 && !stalled) {
                    write_out(now);
                }
            }
        }
    }

    /// Installs a fresh pty (power-on). Caller holds the mutex; must be unplugged.
    void plug(Pty fresh) {
        close_fd(retired_slave);
        pty = std::move(fresh);
        if (!options.link.empty()) {
            publish_link(options.link, pty.path);
        }
        plugged = true;
        emulator.reset();
        queue.clear();
        queued = 0;
        schedule_active = false;
        ++plug_count;
    }
};

PtyStick::PtyStick(PtyStickOptions options, SampleSource source)
    : impl_(std::make_unique<Impl>(std::move(options), std::move(source))) {}

PtyStick::~PtyStick() {
    stop();
}

void PtyStick::start() {
    std::unique_lock<std::mutex> lock(impl_->mutex);
    if (impl_->started) {
        return;
    }
    impl_->wake_fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (impl_->wake_fd < 0) {
        throw_errno("eventfd");
    }
    Pty fresh = open_pty();
    try {
        impl_->plug(std::move(fresh));
    } catch (...) {
        close_fd(impl_->pty.master);
        close_fd(impl_->pty.slave);
        impl_->plugged = false;
        close_fd(impl_->wake_fd);
        throw;
    }
    impl_->started = true;
    impl_->stopping = false;
    impl_->worker = std::thread([this] { impl_->run(); });
}

void PtyStick::stop() noexcept {
    std::unique_lock<std::mutex> lock(impl_->mutex);
    if (!impl_->started) {
        return;
    }
    impl_->stopping = true;
    impl_->wake();
    impl_->cv.notify_all();  // a concurrent unplug() stops waiting
    lock.unlock();
    if (impl_->worker.joinable()) {
        impl_->worker.join();
    }
    lock.lock();
    if (impl_->plugged) {
        impl_->close_pty();
    }
    close_fd(impl_->retired_slave);
    close_fd(impl_->wake_fd);
    impl_->started = false;
    impl_->cv.notify_all();
}

std::string PtyStick::slave_path() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->pty.path;
}

std::string PtyStick::device_path() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->options.link.empty() ? impl_->pty.path : impl_->options.link;
}

void PtyStick::unplug(std::chrono::milliseconds drain_timeout) {
    std::unique_lock<std::mutex> lock(impl_->mutex);
    if (!impl_->started || !impl_->plugged) {
        return;
    }
    impl_->unplug_requested = true;
    impl_->unplug_deadline = Clock::now() + drain_timeout;
    impl_->drained_since.reset();
    impl_->wake();
    impl_->cv.wait(lock, [this] { return !impl_->plugged || impl_->stopping; });
}

void PtyStick::replug() {
    unplug();
    std::unique_lock<std::mutex> lock(impl_->mutex);
    if (!impl_->started) {
        return;
    }
    Pty fresh = open_pty();
    try {
        impl_->plug(std::move(fresh));
    } catch (...) {
        close_fd(impl_->pty.master);
        close_fd(impl_->pty.slave);
        impl_->plugged = false;
        throw;
    }
    impl_->wake();
    impl_->cv.notify_all();
}

void PtyStick::set_dtr(bool asserted) {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->emulator.set_dtr(asserted);
    impl_->wake();
}

void PtyStick::set_stalled(bool stalled) {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    if (impl_->stalled && !stalled) {
        impl_->skip_missed(Clock::now());  // the radio periods during the stall are lost
    }
    impl_->stalled = stalled;
    impl_->wake();
}

void PtyStick::inject(std::vector<std::uint8_t> bytes) {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->enqueue(std::move(bytes), false);
    impl_->wake();
}

void PtyStick::set_faults(const Faults& faults) {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->injector.set(faults);
    impl_->wake();
}

bool PtyStick::wait_bursting(std::chrono::milliseconds timeout) const {
    std::unique_lock<std::mutex> lock(impl_->mutex);
    return impl_->cv.wait_for(lock, timeout, [this] { return impl_->emulator.bursting(); });
}

bool PtyStick::wait_finished(std::chrono::milliseconds timeout) const {
    const Clock::time_point end = Clock::now() + timeout;
    std::unique_lock<std::mutex> lock(impl_->mutex);
    for (;;) {
        // FIONREAD changes without any event on our side: re-check every kDrainCheck.
        if (impl_->emulator.exhausted() && !impl_->emulator.has_pending_async() &&
            impl_->queue.empty() && impl_->unread() == 0) {
            return true;
        }
        const Clock::time_point now = Clock::now();
        if (now >= end) {
            return false;
        }
        impl_->cv.wait_for(lock, std::min<Clock::duration>(kDrainCheck, end - now));
    }
}

std::uint64_t PtyStick::frames_sent() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->frames_sent;
}

PtyStick::Lateness PtyStick::take_lateness() {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return std::exchange(impl_->lateness, Lateness{});
}

std::uint64_t PtyStick::frames_dropped() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->injector.counts().frames_dropped;
}

std::uint64_t PtyStick::frames_truncated() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->injector.counts().frames_truncated;
}

std::uint64_t PtyStick::plug_count() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->plug_count;
}

std::vector<std::uint8_t> PtyStick::host_bytes() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->emulator.host_bytes();
}

std::uint64_t PtyStick::forbidden_commands() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->emulator.forbidden_commands();
}

bool PtyStick::is_plugged() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->plugged;
}

bool PtyStick::is_stalled() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->stalled;
}

bool PtyStick::bursting() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->emulator.bursting();
}

bool PtyStick::mode16() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->emulator.mode16();
}

std::uint64_t PtyStick::wakeups() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->wakeups;
}

std::size_t PtyStick::queued_bytes() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return impl_->queued;
}

std::size_t PtyStick::readable_bytes() const {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    return static_cast<std::size_t>(impl_->unread());
}

}  // namespace zstar::fake
