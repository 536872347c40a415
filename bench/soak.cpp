// zstar-soak: the built zstard under a long, real-time, hostile load, with pass/fail thresholds
// (issue 9, "The suite that keeps it fixed"). A fake receiver (zstar::fake::PtyStick, real-time
// pacing, simulated strokes) on a pty; a population of clients on one epoll thread: well-behaved
// watchers (whose sample gaps and losses are the measure), churners that connect and leave,
// slow readers, stalled ones that never read, and flooders of ?STATUS;/?DEVICES;. The receiver
// is unplugged and replugged every few seconds; every so often hundreds of hostile clients send
// ?STATUS; 30 times each and never read (the attack of issue 9). Every --report-every seconds a
// row: RSS, fds, CPU, clients, samples, losses, the largest gap, drops. At the end the
// thresholds decide the exit code.
#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <signal.h>
#include <sys/epoll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/sensors.hpp"
#include "zstar/version.hpp"

#include "daemon_harness.hpp"

namespace {

namespace fake = zstar::fake;
namespace bench = zstar::bench;
using Clock = std::chrono::steady_clock;
using json = nlohmann::json;
using namespace std::chrono_literals;

constexpr double kSampleRate = 120.0;
constexpr double kMiB = 1024.0;  // KiB per MiB (/proc reports KiB)

struct Options {
    std::string zstard = "daemon/zstard";
    double duration = 120;
    double report_every = 60;
    double warmup = 15;
    unsigned clients = 100;
    unsigned sensors = 1;
    double replug_every = 60;
    double unplugged_for = 1;
    double attack_every = 60;
    unsigned attack_clients = 254;
    unsigned attack_requests = 30;
    double attack_hold = 10;
    double max_gap_ms = 100;
    double max_rss_mib = 32;
    double rss_slack_mib = 4;
    std::uint64_t max_lost = 0;
    std::uint64_t seed = 1;
    bool keep = false;
    std::string log_level = "warn";
};

/// What the client threads saw; the main thread reads it under the mutex.
struct PoolStats {
    std::uint64_t samples = 0;       ///< SAMPLE lines received by the well-behaved clients
    std::uint64_t lost = 0;          ///< samples missing from their streams (by device time)
    std::uint64_t interpolated = 0;  ///< samples the daemon filled in (radio or stall losses)
    std::uint64_t out_of_order = 0;  ///< a device time not after the previous one
    double gap_ms = 0;               ///< largest gap between two samples of a sensor, whole run
    double gap_interval_ms = 0;      ///< the same since the last report
    double gap_net_interval_ms = 0;  ///< the largest net gap (below) since the last report
    double gap_mark_ms = 0;          ///< the same since mark() (the attack's start)
    /// The largest gap less the soak's own pauses within it (see pause_ms): what zstard took.
    double gap_net_ms = 0;
    std::uint64_t watcher_eofs = 0;  ///< well-behaved clients the daemon disconnected
    std::uint64_t connects = 0;      ///< connections opened (all roles; churn)
    std::uint64_t refused = 0;       ///< connections that failed or were refused
    std::uint64_t disconnected = 0;  ///< slow/stalled clients the daemon closed
    std::uint64_t flood_requests = 0;
    std::uint64_t flood_replies = 0;
    std::uint64_t flood_errors = 0;  ///< ERRORs (the rate limit) received by the flooders
    /// The client thread's own longest pause between two turns (a loaded host, not zstard: a
    /// gap that comes with a pause as long is the machine's).
    double pause_ms = 0;
    double pause_interval_ms = 0;
    /// The same for the fake receiver: the longest time without a frame written (outside
    /// replugs). A gap as long as it is the host's or the fake's, not zstard's.
    double stick_pause_ms = 0;
    double stick_pause_interval_ms = 0;
    /// The fake receiver's worker late on its radio schedule (a period produced that long after
    /// its time): the host not running it. Subtracted from the gaps it falls in.
    double stick_late_ms = 0;
    double stick_late_interval_ms = 0;
    /// zstard's own read delay: the longest time bytes sat readable in the tty (moved there by
    /// the kernel from the fake's master) without zstard reading them. A gap much longer than
    /// this happened before the bytes reached zstard (the fake, or the kernel's pty worker).
    double ready_unread_ms = 0;
    double ready_unread_interval_ms = 0;
    /// Gaps over the threshold: when, where (printed with the next report, to explain it).
    std::vector<std::string> events;
};

enum class Role : std::uint8_t { Watcher, Churner, Slow, Stalled, Flooder };

/// The client population, served by one thread with epoll (as many client processes would be
/// by the kernel, without 100 threads competing for two cores).
class Pool {
public:
    Pool(const Options& o,
         std::string socket,
         const std::atomic<int>& epoch,
         std::function<std::uint64_t()> frames_sent,
         std::function<zstar::fake::PtyStick::Lateness()> lateness,
         std::function<std::size_t()> readable)
        : socket_(std::move(socket))
        , epoch_(epoch)
        , max_gap_ms_(o.max_gap_ms)
        , t0_(bench::now_s())
        , frames_sent_(std::move(frames_sent))
        , lateness_(std::move(lateness))
        , readable_(std::move(readable))
        , rng_(o.seed) {
        const unsigned n = std::max(5U, o.clients);
        const unsigned watchers = std::max(1U, n / 5);
        const unsigned flooders = n / 10;
        const unsigned slow = n * 15 / 100;
        const unsigned stalled = n * 15 / 100;
        const unsigned churners = n - watchers - flooders - slow - stalled;
        const auto add = [this](Role r, unsigned count) {
            for (unsigned i = 0; i < count; ++i) {
                conns_.push_back(Conn{});
                conns_.back().role = r;
            }
        };
        add(Role::Watcher, watchers);
        add(Role::Churner, churners);
        add(Role::Slow, slow);
        add(Role::Stalled, stalled);
        add(Role::Flooder, flooders);
        epoll_ = ::epoll_create1(EPOLL_CLOEXEC);
    }
    ~Pool() {
        stop();
        ::close(epoll_);
    }
    Pool(const Pool&) = delete;
    Pool& operator=(const Pool&) = delete;

    void start() {
        thread_ = std::thread([this] { run(); });
    }
    /// Stops the thread and closes every connection.
    void stop() {
        stop_ = true;
        if (thread_.joinable()) {
            thread_.join();
        }
        for (auto& c : conns_) {
            close(c);
        }
    }
    [[nodiscard]] std::size_t size() const { return conns_.size(); }
    /// Fewest and most samples one well-behaved client received (after stop()).
    [[nodiscard]] std::pair<std::uint64_t, std::uint64_t> watcher_samples() const {
        std::uint64_t lo = std::numeric_limits<std::uint64_t>::max();
        std::uint64_t hi = 0;
        for (const Conn& c : conns_) {
            if (c.role == Role::Watcher) {
                lo = std::min(lo, c.samples);
                hi = std::max(hi, c.samples);
            }
        }
        return {lo, hi};
    }
    [[nodiscard]] std::size_t watchers() const {
        return static_cast<std::size_t>(std::count_if(
            conns_.begin(), conns_.end(), [](const Conn& c) { return c.role == Role::Watcher; }));
    }

    /// The counters so far; the interval's largest gap starts again.
    PoolStats report() {
        const std::lock_guard lock(mutex_);
        PoolStats s = stats_;
        stats_.gap_interval_ms = 0;
        stats_.gap_net_interval_ms = 0;
        stats_.pause_interval_ms = 0;
        stats_.stick_pause_interval_ms = 0;
        stats_.stick_late_interval_ms = 0;
        stats_.ready_unread_interval_ms = 0;
        stats_.events.clear();
        return s;
    }
    PoolStats peek() {
        const std::lock_guard lock(mutex_);
        return stats_;
    }
    void mark() {
        const std::lock_guard lock(mutex_);
        stats_.gap_mark_ms = 0;
    }
    /// Samples reach the well-behaved clients now, since the last replug. A replug or an attack
    /// starts only then: a gap that spans a replug is not counted, so a stall that went on into
    /// one would be hidden.
    [[nodiscard]] bool flowing() const {
        return seen_epoch_.load() == epoch_.load() && bench::now_s() - last_sample_.load() < 0.2;
    }

private:
    struct Conn {
        Role role = Role::Watcher;
        int fd = -1;
        std::string buffer;
        bool seen_version = false;
        Clock::time_point reopen_at{};  ///< when closed: when to connect again
        Clock::time_point deadline{};   ///< churner: leave; stalled: recycle; slow: next read
        Clock::time_point next_flood{};
        int epoch = -1;
        std::uint64_t samples = 0;  ///< over all its connections
        std::array<double, zstar::kMaxSensors> last_t{};
        std::array<double, zstar::kMaxSensors> last_arrival{};
    };

    void open(Conn& c, Clock::time_point now, PoolStats& d) {
        c.fd = bench::connect_unix(socket_, c.role == Role::Stalled ? 4096 : 0);
        if (c.fd < 0) {
            ++d.refused;
            c.reopen_at = now + 500ms;
            return;
        }
        ++d.connects;
        ::fcntl(c.fd, F_SETFL, ::fcntl(c.fd, F_GETFL) | O_NONBLOCK);
        c.buffer.clear();
        c.seen_version = false;
        c.epoch = -1;
        std::string hello;
        switch (c.role) {
            case Role::Watcher:
                hello = R"(?WATCH={"enable":true,"samples":true,"positions":false};)";
                break;
            case Role::Churner: {
                static constexpr std::array<const char*, 4> kPolicies{
                    R"(?WATCH={"enable":true,"samples":true};)",
                    R"(?WATCH={"enable":true};)",
                    R"(?WATCH={"enable":true,"samples":true,"rate":10,"path":false};)",
                    "?VERSION;"};
                hello = kPolicies[pick(kPolicies.size())];
                c.deadline = now + std::chrono::milliseconds(200 + pick(2800));
                break;
            }
            case Role::Slow:
            case Role::Stalled:
                hello = R"(?WATCH={"enable":true,"samples":true};)";
                c.deadline = c.role == Role::Slow ? now + 100ms : now + 30s;
                break;
            case Role::Flooder:
                hello = "?VERSION;";
                c.next_flood = now;
                break;
        }
        hello += '\n';
        static_cast<void>(::send(c.fd, hello.data(), hello.size(), MSG_DONTWAIT | MSG_NOSIGNAL));
        epoll_event ev{};
        // Stalled clients never read: they only learn that the daemon has closed them.
        ev.events = c.role == Role::Stalled ? EPOLLRDHUP : (c.role == Role::Slow ? 0U : EPOLLIN);
        ev.data.u64 = static_cast<std::uint64_t>(&c - conns_.data());
        ::epoll_ctl(epoll_, EPOLL_CTL_ADD, c.fd, &ev);
    }

    void close(Conn& c) {
        if (c.fd >= 0) {
            ::epoll_ctl(epoll_, EPOLL_CTL_DEL, c.fd, nullptr);
            ::close(c.fd);
            c.fd = -1;
        }
    }

    /// The daemon closed `c` (or refused it): count it, connect again shortly.
    void lost_connection(Conn& c, Clock::time_point now, PoolStats& d) {
        if (!c.seen_version) {
            ++d.refused;
        } else if (c.role == Role::Watcher) {
            ++d.watcher_eofs;
        } else if (c.role != Role::Churner) {
            ++d.disconnected;
        }
        close(c);
        c.reopen_at = now + 200ms;
    }

    /// Reads what is there (at most `limit` bytes) and handles its lines; false at the end of
    /// the stream.
    bool drain(Conn& c, std::size_t limit, double stamp, PoolStats& d) {
        std::size_t total = 0;
        bool open = true;
        while (total < limit) {
            const std::size_t want = std::min(chunk_.size(), limit - total);
            const ssize_t n = ::recv(c.fd, chunk_.data(), want, MSG_DONTWAIT);
            if (n == 0) {
                open = false;
                break;
            }
            if (n < 0) {
                if (errno == EINTR) {
                    continue;
                }
                open = errno == EAGAIN;  // == EWOULDBLOCK on Linux
                break;
            }
            total += static_cast<std::size_t>(n);
            c.buffer.append(chunk_.data(), static_cast<std::size_t>(n));
        }
        std::size_t start = 0;
        for (std::size_t nl = c.buffer.find('\n'); nl != std::string::npos;
             nl = c.buffer.find('\n', start)) {
            on_line(c, std::string_view(c.buffer).substr(start, nl - start), stamp, d);
            start = nl + 1;
        }
        c.buffer.erase(0, start);
        return open;
    }

    static std::string fmt_event(
        double at, std::ptrdiff_t conn, std::size_t sensor, double gap, double net, int epoch) {
        // Wall-clock time too, to find the moment in zstard.log.
        const auto wall = std::chrono::system_clock::now();
        const std::time_t secs = std::chrono::system_clock::to_time_t(wall);
        std::tm tm{};
        localtime_r(&secs, &tm);
        const auto ms =
            std::chrono::duration_cast<std::chrono::milliseconds>(wall.time_since_epoch()).count() %
            1000;
        char text[200];
        std::snprintf(text,
                      sizeof text,
                      "gap at %.3f s (%02d:%02d:%02d.%03d): client %td, sensor %zu, %.1f ms "
                      "between two samples, %.1f ms net of the soak's own pauses (replug "
                      "epoch %d)",
                      at,
                      tm.tm_hour,
                      tm.tm_min,
                      tm.tm_sec,
                      static_cast<int>(ms),
                      conn,
                      sensor,
                      gap,
                      net,
                      epoch);
        return text;
    }

    static std::optional<double> number_after(std::string_view line, std::string_view key) {
        const auto at = line.find(key);
        if (at == std::string_view::npos) {
            return std::nullopt;
        }
        const std::string text(line.substr(at + key.size(), 32));
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        return end != text.c_str() ? std::optional<double>(v) : std::nullopt;
    }

    void on_line(Conn& c, std::string_view line, double stamp, PoolStats& d) {
        if (line.starts_with(R"({"class":"VERSION")")) {
            c.seen_version = true;
            return;
        }
        if (c.role == Role::Flooder) {
            if (line.starts_with(R"({"class":"ERROR")")) {
                ++d.flood_errors;
            } else if (line.starts_with(R"({"class":"STATUS")") ||
                       line.starts_with(R"({"class":"DEVICES")")) {
                ++d.flood_replies;
            }
            return;
        }
        if (c.role != Role::Watcher || !line.starts_with(R"({"class":"SAMPLE")")) {
            return;
        }
        const auto sensor = number_after(line, R"("sensor":)");
        const auto t = number_after(line, R"("t":)");
        if (!sensor || !t || *sensor < 0 || *sensor >= static_cast<double>(zstar::kMaxSensors)) {
            return;
        }
        // The receiver was unplugged or replugged since this client's last sample: device
        // time restarts and the pause is not a gap.
        if (const int e = epoch_.load(); e != c.epoch) {
            c.epoch = e;
            c.last_t.fill(std::numeric_limits<double>::quiet_NaN());
        }
        const auto s = static_cast<std::size_t>(*sensor);
        ++d.samples;
        ++c.samples;
        seen_epoch_.store(c.epoch);
        last_sample_.store(stamp);
        if (line.find(R"("interpolated":true)") != std::string_view::npos) {
            ++d.interpolated;
        }
        if (!std::isnan(c.last_t[s])) {
            const long long steps = std::llround((*t - c.last_t[s]) * kSampleRate);
            if (steps > 1) {
                d.lost += static_cast<std::uint64_t>(steps - 1);
            } else if (steps < 1) {
                ++d.out_of_order;
            }
            const double gap = (stamp - c.last_arrival[s]) * 1e3;
            // Only a gap well over a radio period can hold a pause worth subtracting.
            const double net =
                gap > 40 ? std::max(0.0, gap - paused_ms(c.last_arrival[s], stamp)) : gap;
            d.gap_ms = std::max(d.gap_ms, gap);
            d.gap_net_ms = std::max(d.gap_net_ms, net);
            if (gap > max_gap_ms_ && d.events.size() < 4) {
                d.events.push_back(
                    fmt_event(stamp - t0_, &c - conns_.data(), s, gap, net, c.epoch));
            }
        }
        c.last_t[s] = *t;
        c.last_arrival[s] = stamp;
    }

    void run() {
        std::vector<epoll_event> ready(conns_.size() + 1);
        double turn = bench::now_s();
        while (!stop_) {
            PoolStats d;
            const int k = ::epoll_wait(epoll_, ready.data(), static_cast<int>(ready.size()), 5);
            const double stamp = bench::now_s();
            // epoll_wait waits 5 ms at most: anything much longer is this thread not running.
            d.pause_ms = std::max(0.0, (stamp - turn) * 1e3 - 5);
            turn = stamp;
            // Kept for the gaps that span them (the longest a stalled zstard ever took: 5 s).
            if (d.pause_ms > 1) {
                pauses_.emplace_back(stamp - d.pause_ms / 1e3, stamp);
            }
            // The fake receiver's worker late on its radio schedule: the frames it did not
            // write were not zstard's to deliver.
            if (const auto [at, late] = lateness_(); late > 1ms) {
                const double end = std::chrono::duration<double>(at.time_since_epoch()).count();
                pauses_.emplace_back(end - std::chrono::duration<double>(late).count(), end);
                d.stick_late_ms = std::chrono::duration<double, std::milli>(late).count();
            }
            if (const std::size_t readable = readable_(); readable > 0) {
                if (readable_since_ < 0) {
                    readable_since_ = stamp;
                }
                d.ready_unread_ms = (stamp - readable_since_) * 1e3;
            } else {
                readable_since_ = -1;
            }
            while (!pauses_.empty() && pauses_.front().second < stamp - 10) {
                pauses_.pop_front();
            }
            // The fake receiver's pauses, from its first frame after each (re)plug on.
            const std::uint64_t frames = frames_sent_();
            const int epoch = epoch_.load();
            if (epoch != frames_epoch_) {
                frames_epoch_ = epoch;
                frames_flowing_ = false;
                frames_ = frames;
            } else if (frames != frames_) {
                if (frames_flowing_) {
                    d.stick_pause_ms = (stamp - frames_at_) * 1e3;
                }
                frames_flowing_ = true;
                frames_ = frames;
                frames_at_ = stamp;
            }
            auto now = Clock::now();
            for (int r = 0; r < k; ++r) {
                const epoll_event& ev = ready[static_cast<std::size_t>(r)];
                Conn& c = conns_[ev.data.u64];
                if (c.fd < 0) {
                    continue;
                }
                if (c.role == Role::Stalled || !drain(c, 1U << 20, stamp, d)) {
                    lost_connection(c, now, d);
                }
            }
            now = Clock::now();
            for (auto& c : conns_) {
                if (c.fd < 0) {
                    if (now >= c.reopen_at && !stop_) {
                        open(c, now, d);
                    }
                    continue;
                }
                switch (c.role) {
                    case Role::Churner:
                    case Role::Stalled:
                        if (now >= c.deadline) {
                            close(c);  // leaves on its own: connects again at once
                            open(c, now, d);
                        }
                        break;
                    case Role::Slow:
                        // 1 KiB every 100 ms: less than one sensor's samples at 120 Hz.
                        if (now >= c.deadline) {
                            c.deadline += 100ms;
                            if (!drain(c, 1024, bench::now_s(), d)) {
                                lost_connection(c, now, d);
                            }
                        }
                        break;
                    case Role::Flooder:
                        // 100 requests a second, well over the daemon's limit.
                        if (now >= c.next_flood) {
                            c.next_flood += 20ms;
                            static const std::string kFlood = "?STATUS;\n?DEVICES;\n";
                            if (::send(c.fd,
                                       kFlood.data(),
                                       kFlood.size(),
                                       MSG_DONTWAIT | MSG_NOSIGNAL) > 0) {
                                d.flood_requests += 2;
                            }
                        }
                        break;
                    case Role::Watcher:
                        break;
                }
            }
            const std::lock_guard lock(mutex_);
            stats_.samples += d.samples;
            stats_.lost += d.lost;
            stats_.interpolated += d.interpolated;
            stats_.out_of_order += d.out_of_order;
            stats_.gap_ms = std::max(stats_.gap_ms, d.gap_ms);
            stats_.gap_net_ms = std::max(stats_.gap_net_ms, d.gap_net_ms);
            stats_.gap_interval_ms = std::max(stats_.gap_interval_ms, d.gap_ms);
            stats_.gap_net_interval_ms = std::max(stats_.gap_net_interval_ms, d.gap_net_ms);
            stats_.gap_mark_ms = std::max(stats_.gap_mark_ms, d.gap_ms);
            stats_.pause_ms = std::max(stats_.pause_ms, d.pause_ms);
            stats_.pause_interval_ms = std::max(stats_.pause_interval_ms, d.pause_ms);
            stats_.stick_pause_ms = std::max(stats_.stick_pause_ms, d.stick_pause_ms);
            stats_.stick_pause_interval_ms =
                std::max(stats_.stick_pause_interval_ms, d.stick_pause_ms);
            stats_.ready_unread_ms = std::max(stats_.ready_unread_ms, d.ready_unread_ms);
            stats_.ready_unread_interval_ms =
                std::max(stats_.ready_unread_interval_ms, d.ready_unread_ms);
            stats_.stick_late_ms = std::max(stats_.stick_late_ms, d.stick_late_ms);
            stats_.stick_late_interval_ms =
                std::max(stats_.stick_late_interval_ms, d.stick_late_ms);
            stats_.watcher_eofs += d.watcher_eofs;
            stats_.connects += d.connects;
            stats_.refused += d.refused;
            stats_.disconnected += d.disconnected;
            stats_.flood_requests += d.flood_requests;
            stats_.flood_replies += d.flood_replies;
            stats_.flood_errors += d.flood_errors;
            if (stats_.events.size() < 32) {
                stats_.events.insert(stats_.events.end(), d.events.begin(), d.events.end());
            }
        }
    }

    /// How long, within [from, to], the soak itself was not running (the union of its client
    /// thread's and its fake receiver's pauses, which may overlap), in ms.
    [[nodiscard]] double paused_ms(double from, double to) const {
        std::vector<std::pair<double, double>> within;
        for (const auto& [start, end] : pauses_) {
            if (end > from && start < to) {
                within.emplace_back(std::max(start, from), std::min(end, to));
            }
        }
        std::sort(within.begin(), within.end());
        double total = 0;
        double covered = from;  // the union so far ends here
        for (const auto& [start, end] : within) {
            if (end > covered) {
                total += end - std::max(start, covered);
                covered = end;
            }
        }
        return total * 1e3;
    }

    std::size_t pick(std::size_t n) {
        return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng_);
    }

    std::string socket_;
    const std::atomic<int>& epoch_;
    double max_gap_ms_;
    double t0_;
    /// The soak's own pauses of the last 10 s, (start, end) in s: its client thread not
    /// running, its fake receiver's worker late on the radio schedule.
    std::deque<std::pair<double, double>> pauses_;
    std::function<std::uint64_t()> frames_sent_;  ///< by the fake receiver
    std::function<zstar::fake::PtyStick::Lateness()> lateness_;
    std::function<std::size_t()> readable_;  ///< bytes readable in the tty, not yet read
    double readable_since_ = -1;             ///< since when (s), or -1: none
    std::uint64_t frames_ = 0;
    double frames_at_ = 0;
    int frames_epoch_ = -1;
    bool frames_flowing_ = false;
    std::atomic<int> seen_epoch_{-1};  ///< of the latest sample a well-behaved client got
    std::atomic<double> last_sample_{0};
    std::mt19937_64 rng_;
    std::vector<Conn> conns_;
    int epoll_ = -1;
    std::array<char, 65536> chunk_{};
    std::atomic<bool> stop_{false};
    std::thread thread_;
    std::mutex mutex_;
    PoolStats stats_;
};

/// A client of the soak itself, for STATUS (blocking, with a deadline).
class Control {
public:
    explicit Control(const std::string& socket)
        : fd_(bench::connect_unix(socket)) {
        timeval tv{0, 200000};
        ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    }
    ~Control() { close(); }
    Control(const Control&) = delete;
    Control& operator=(const Control&) = delete;
    void close() {
        if (fd_ >= 0) {
            ::close(fd_);
            fd_ = -1;
        }
    }
    /// ?STATUS={"clients":true}; (a daemon before protocol 1.2 ignores the body and lists every
    /// client anyway), or nothing within `timeout`.
    std::optional<json> status(std::chrono::milliseconds timeout = 3s) {
        if (fd_ < 0 || !bench::send_all(fd_, "?STATUS={\"clients\":true};\n")) {
            return std::nullopt;
        }
        const auto deadline = Clock::now() + timeout;
        std::array<char, 65536> chunk{};
        while (Clock::now() < deadline) {
            for (auto nl = buffer_.find('\n'); nl != std::string::npos; nl = buffer_.find('\n')) {
                const std::string line = buffer_.substr(0, nl);
                buffer_.erase(0, nl + 1);
                if (line.starts_with(R"({"class":"STATUS")")) {
                    json j = json::parse(line, nullptr, false);
                    if (!j.is_discarded()) {
                        return j;
                    }
                }
            }
            const ssize_t n = ::recv(fd_, chunk.data(), chunk.size(), 0);
            if (n == 0) {
                close();
                return std::nullopt;
            }
            if (n > 0) {
                buffer_.append(chunk.data(), static_cast<std::size_t>(n));
            }
        }
        return std::nullopt;
    }

private:
    int fd_ = -1;
    std::string buffer_;
};

/// Seconds as the clock's duration (time points of a double duration do not assign).
Clock::duration secs(double seconds) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

double mib(long kib) {
    return static_cast<double>(kib) / kMiB;
}

long rss_kib(pid_t pid) {
    return bench::proc_stats(pid).rss_kib;
}

std::uint64_t field(const std::optional<json>& j, const char* name) {
    if (!j || !j->contains(name) || !(*j)[name].is_number_unsigned()) {
        return 0;
    }
    return (*j)[name].get<std::uint64_t>();
}

std::uint64_t per_client_dropped(const std::optional<json>& j) {
    std::uint64_t total = 0;
    if (j && j->contains("per_client") && (*j)["per_client"].is_array()) {
        for (const auto& c : (*j)["per_client"]) {
            total += c.value("dropped", std::uint64_t{0});
        }
    }
    return total;
}

/// The host's load averages (other work on the machine shows in the gaps).
std::string loadavg() {
    std::ifstream in("/proc/loadavg");
    std::string one;
    std::string five;
    std::string fifteen;
    in >> one >> five >> fifteen;
    return one + " " + five + " " + fifteen;
}

bool daemon_alive(pid_t pid) {
    int status = 0;
    return ::waitpid(pid, &status, WNOHANG) == 0;
}

/// The unplug/replug cycle, on its own thread (unplug() waits for the daemon to drain). Never
/// during an attack (`hold`): the pause of a replug is not counted as a gap, and would hide one.
class Replugger {
public:
    Replugger(fake::PtyStick& stick,
              const Options& o,
              std::atomic<int>& epoch,
              std::function<bool()> may_start)
        : stick_(stick)
        , every_(o.replug_every)
        , off_(o.unplugged_for)
        , epoch_(epoch)
        , may_start_(std::move(may_start)) {
        if (every_ > 0) {
            thread_ = std::thread([this] { run(); });
        }
    }
    ~Replugger() { stop(); }
    Replugger(const Replugger&) = delete;
    Replugger& operator=(const Replugger&) = delete;
    /// Ends the cycle with the receiver plugged in.
    void stop() {
        {
            const std::lock_guard lock(mutex_);
            stop_ = true;
        }
        wake_.notify_all();
        if (thread_.joinable()) {
            thread_.join();
        }
    }
    [[nodiscard]] unsigned count() const { return count_.load(); }
    /// Unplugging, unplugged or replugging now.
    [[nodiscard]] bool busy() const { return busy_.load(); }

private:
    bool sleep(double seconds) {
        std::unique_lock lock(mutex_);
        return !wake_.wait_for(
            lock, std::chrono::duration<double>(seconds), [this] { return stop_; });
    }
    void run() {
        while (sleep(every_)) {
            busy_ = true;  // (before the check: the attack tests it the other way round)
            while (!may_start_()) {
                busy_ = false;
                if (!sleep(0.1)) {
                    return;
                }
                busy_ = true;
            }
            ++epoch_;
            stick_.unplug();
            sleep(off_);  // replugged even when stopping: the run ends with the receiver in
            stick_.replug();
            ++epoch_;
            ++count_;
            busy_ = false;
        }
    }
    fake::PtyStick& stick_;
    double every_;
    double off_;
    std::atomic<int>& epoch_;
    std::function<bool()> may_start_;
    std::atomic<unsigned> count_{0};
    std::atomic<bool> busy_{false};
    std::mutex mutex_;
    std::condition_variable wake_;
    bool stop_ = false;
    std::thread thread_;
};

/// The attack of issue 9: `clients` connections that each send ?STATUS; `requests` times (every
/// second one ?STATUS={"clients":true};, the reply that lists every client) and never read. All
/// connect first and the floods go out together once zstard has accepted them: the worst case,
/// every reply as large as the crowd makes it.
struct Attack {
    std::vector<int> fds;
    unsigned connected = 0;
    unsigned refused = 0;

    void start(const std::string& socket, const Options& o, pid_t daemon) {
        std::string plain;
        std::string full;
        for (unsigned i = 0; i < o.attack_requests; ++i) {
            plain += "?STATUS;\n";
            full += "?STATUS={\"clients\":true};\n";
        }
        const int fds_before = bench::fd_count(daemon);
        for (unsigned i = 0; i < o.attack_clients; ++i) {
            const int fd = bench::connect_unix(socket);
            if (fd < 0) {
                ++refused;
                continue;
            }
            ++connected;
            fds.push_back(fd);
        }
        const auto deadline = Clock::now() + 3s;
        while (Clock::now() < deadline &&
               bench::fd_count(daemon) < fds_before + static_cast<int>(connected)) {
            std::this_thread::sleep_for(10ms);
        }
        for (std::size_t i = 0; i < fds.size(); ++i) {
            bench::send_all(fds[i], i % 2 == 0 ? plain : full);
        }
    }
    void stop() {
        for (const int fd : fds) {
            ::close(fd);
        }
        fds.clear();
    }
};

void print_header() {
    std::printf("%7s %8s %8s %5s %6s %7s %9s %6s %8s %7s %7s %7s %8s %7s %7s\n",
                "time s",
                "RSS MiB",
                "peak MiB",
                "fds",
                "CPU %",
                "clients",
                "samples",
                "lost",
                "gap ms",
                "net ms",
                "drops",
                "dropped",
                "limited",
                "connects",
                "replugs");
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a bench: std::terminate prints what failed
int main(int argc, char** argv) {
    Options o;
    CLI::App app{
        "zstar-soak: runs the built zstard for --duration seconds on a real-time fake receiver "
        "with 100 clients (well-behaved watchers, churners, slow readers, stalled ones, "
        "?STATUS;/?DEVICES; flooders), unplugs and replugs the receiver, and repeats the attack "
        "of issue 9 (254 clients x 30 ?STATUS; that never read). Prints RSS, fds, CPU, losses, "
        "the largest sample gap and drops every --report-every seconds and at the end, and "
        "exits non-zero when a threshold fails."};
    app.footer(
        "Thresholds (exit 1 when one fails):\n"
        "  gap     no well-behaved client sees two samples of a sensor more than --max-gap-ms\n"
        "          apart (outside unplug/replug)\n"
        "  lost    well-behaved clients miss (or get interpolated) at most --max-lost samples,\n"
        "          and none of them is ever disconnected\n"
        "  RSS     zstard's peak RSS (VmHWM, so during and after the attacks) stays under\n"
        "          --max-rss-mib; flat: the RSS at the end, clients still connected, is within\n"
        "          --rss-slack-mib of the RSS after the warm-up\n"
        "  fds     once every client has left, zstard has no more descriptors than before the\n"
        "          first one came (and it is still running)\n"
        "Exit status: 0 pass, 1 a threshold failed, 2 the run could not be set up.\n"
        "Example (CI, 2 minutes): zstar-soak --zstard daemon/zstard --duration 120 "
        "--report-every 30 --replug-every 30 --attack-every 50");
    app.set_version_flag("--version", std::string("zstar-soak ") + zstar::kRelease);
    app.add_option("--zstard",
                   o.zstard,
                   "Path of the zstard binary (default: daemon/zstard, from the build dir)");
    app.add_option("--duration", o.duration, "Seconds to run")->check(CLI::Range(10.0, 86400.0));
    app.add_option("--report-every", o.report_every, "Seconds between report rows")
        ->check(CLI::Range(1.0, 86400.0));
    app.add_option(
           "--warmup", o.warmup, "Seconds before the RSS taken as the reference (no attack before)")
        ->check(CLI::Range(1.0, 3600.0));
    app.add_option("--clients",
                   o.clients,
                   "Clients besides the attack: 1/5 watchers, 1/10 flooders, 15% slow, 15% "
                   "stalled, the rest churn")
        ->check(CLI::Range(5, 1000));
    app.add_option("--sensors", o.sensors, "Sensors of the fake receiver (120 Hz each)")
        ->check(CLI::Range(1, static_cast<int>(zstar::kMaxSensors)));
    app.add_option(
           "--replug-every", o.replug_every, "Seconds between unplugs of the receiver (0: never)")
        ->check(CLI::Range(0.0, 86400.0));
    app.add_option("--unplugged-for", o.unplugged_for, "Seconds the receiver stays unplugged")
        ->check(CLI::Range(0.0, 60.0));
    app.add_option("--attack-every",
                   o.attack_every,
                   "Seconds between attacks, the first after the warm-up (0: none)")
        ->check(CLI::Range(0.0, 86400.0));
    app.add_option("--attack-clients", o.attack_clients, "Hostile clients per attack")
        ->check(CLI::Range(0, 4000));
    app.add_option("--attack-requests", o.attack_requests, "?STATUS; each hostile client sends")
        ->check(CLI::Range(1, 400));
    app.add_option("--attack-hold",
                   o.attack_hold,
                   "Seconds the hostile clients stay connected without reading")
        ->check(CLI::Range(0.5, 600.0));
    app.add_option(
        "--max-gap-ms", o.max_gap_ms, "Threshold: largest sample gap of a well-behaved client");
    app.add_option("--max-lost", o.max_lost, "Threshold: samples well-behaved clients may miss");
    app.add_option("--max-rss-mib", o.max_rss_mib, "Threshold: zstard's peak RSS");
    app.add_option("--rss-slack-mib", o.rss_slack_mib, "Threshold: end RSS above the warm-up RSS");
    app.add_option("--seed", o.seed, "Seed of the simulated strokes and of the churn");
    app.add_option(
        "--zstard-log-level", o.log_level, "zstard's --log-level (its log is zstard.log)");
    app.add_flag("--keep", o.keep, "Keep the run's directory (zstard.log, config) in /tmp");
    CLI11_PARSE(app, argc, argv);
    if (::access(o.zstard.c_str(), X_OK) != 0) {
        std::fprintf(stderr,
                     "zstar-soak: %s not found (run from the build directory or pass --zstard)\n",
                     o.zstard.c_str());
        return 2;
    }
    ::signal(SIGPIPE, SIG_IGN);
    // Every client (and the attack's) is a descriptor here.
    const std::filesystem::path dir =
        std::filesystem::temp_directory_path() / ("zstar-soak-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    const std::string socket = (dir / "zstard.sock").string();
    const std::string config = (dir / "zstard.conf").string();
    const std::string log = (dir / "zstard.log").string();
    {
        // Room for the attack on top of the clients; a quick reconnect after each replug.
        std::ofstream(config) << "[daemon]\nmax_clients = " << o.clients + o.attack_clients + 16
                              << "\n[receiver]\nbackoff_max_ms = 500\n";
    }

    fake::PtyStickOptions so;
    so.stick.sensors = o.sensors;
    so.pacing = fake::Pacing::RealTime;
    so.link = (dir / "zstar3").string();
    zstar::sim::SimConfig sim;
    sim.seed = o.seed;
    fake::PtyStick stick(so, fake::simulated_source(sim));
    stick.start();
    bench::DaemonLaunch launch;
    launch.exe = o.zstard;
    launch.device = stick.device_path();
    launch.socket = socket;
    launch.config = config;
    launch.log_file = log;
    launch.log_level = o.log_level;
    const pid_t pid = bench::spawn_daemon(launch);
    if (!stick.wait_bursting(10s) || !daemon_alive(pid)) {
        std::fprintf(stderr, "zstar-soak: zstard did not start streaming (see %s)\n", log.c_str());
        ::kill(pid, SIGTERM);
        return 2;
    }
    std::this_thread::sleep_for(500ms);
    const int baseline_fds = bench::fd_count(pid);
    std::printf("zstar-soak %s: zstard %s (pid %d), %u sensor(s), %u clients, %g s; %s\n",
                zstar::kRelease,
                o.zstard.c_str(),
                static_cast<int>(pid),
                o.sensors,
                o.clients,
                o.duration,
                dir.c_str());
    std::printf("zstard before any client: RSS %.1f MiB, %d fds; load %s\n",
                mib(rss_kib(pid)),
                baseline_fds,
                loadavg().c_str());
    std::fflush(stdout);

    std::atomic<int> epoch{0};
    Pool pool(
        o,
        socket,
        epoch,
        [&stick] { return stick.frames_sent(); },
        [&stick] { return stick.take_lateness(); },
        [&stick] { return stick.readable_bytes(); });
    Control control(socket);
    pool.start();
    std::atomic<bool> attacking{false};
    Replugger replugger(
        stick, o, epoch, [&attacking, &pool] { return !attacking.load() && pool.flowing(); });

    const auto t0 = Clock::now();
    const auto end = t0 + secs(o.duration);
    const auto elapsed = [&] {
        return std::chrono::duration<double>(Clock::now() - t0).count();
    };
    auto next_report = t0 + secs(o.report_every);
    auto next_attack = t0 + secs(o.warmup + 5);
    double warm_rss = -1;
    double rss_max = 0;  ///< of the 100 ms samples (VmHWM can lag behind them)
    double cpu_at_report = bench::cpu_seconds(pid);
    auto time_at_report = Clock::now();
    enum class Phase { Idle, Holding, Settling } phase = Phase::Idle;
    Attack attack;
    Clock::time_point phase_end{};
    double attack_before = 0;
    double attack_max = 0;
    double after_1s = 0;
    int attacks = 0;
    double attack_gap_max = 0;
    double attack_rss_max = 0;
    constexpr double kSettle = 4;  // seconds after an attack: the memory is given back in 1 s

    const auto report = [&](const char* label) {
        const auto status = control.status();
        const PoolStats p = pool.report();
        const bench::ProcStats ps = bench::proc_stats(pid);
        const auto now = Clock::now();
        const double wall = std::chrono::duration<double>(now - time_at_report).count();
        const double cpu = wall > 0 ? 100.0 * (ps.cpu_s - cpu_at_report) / wall : 0;
        cpu_at_report = ps.cpu_s;
        time_at_report = now;
        std::printf(
            "%7s %8.1f %8.1f %5d %6.1f %7s %9llu %6llu %8.1f %7.1f %7llu %7llu %8llu %7llu %7u\n",
            label,
            mib(ps.rss_kib),
            mib(ps.hwm_kib),
            bench::fd_count(pid),
            cpu,
            status ? std::to_string(field(status, "clients")).c_str() : "n/a",
            static_cast<unsigned long long>(p.samples),
            static_cast<unsigned long long>(p.lost) + p.interpolated,
            p.gap_interval_ms,
            p.gap_net_interval_ms,
            static_cast<unsigned long long>(per_client_dropped(status)),
            static_cast<unsigned long long>(field(status, "clients_dropped")),
            static_cast<unsigned long long>(field(status, "requests_limited")),
            static_cast<unsigned long long>(p.connects),
            replugger.count());
        for (const auto& e : p.events) {
            std::printf("        %s\n", e.c_str());
        }
        if (!p.events.empty()) {
            std::printf(
                "        (meanwhile the fake receiver wrote no frame for up to %.1f ms and "
                "ran up to %.1f ms late on its schedule, the soak's client thread paused up "
                "to %.1f ms, zstard left bytes readable in the tty unread for up to %.1f ms; "
                "load %s)\n",
                p.stick_pause_interval_ms,
                p.stick_late_interval_ms,
                p.pause_interval_ms,
                p.ready_unread_interval_ms,
                loadavg().c_str());
        }
        std::fflush(stdout);
    };

    print_header();
    while (Clock::now() < end || phase != Phase::Idle) {
        std::this_thread::sleep_for(100ms);
        const auto now = Clock::now();
        const double rss = mib(rss_kib(pid));
        rss_max = std::max(rss_max, rss);
        if (warm_rss < 0 && elapsed() >= o.warmup) {
            warm_rss = rss;
        }
        switch (phase) {
            case Phase::Idle:
                if (o.attack_every > 0 && o.attack_clients > 0 && now >= next_attack &&
                    now + secs(o.attack_hold + kSettle) < end) {
                    attacking = true;
                    if (replugger.busy() || !pool.flowing()) {
                        attacking = false;  // after the replug, once samples flow again
                        break;
                    }
                    attack_before = rss;
                    attack_max = rss;
                    pool.mark();
                    attack = Attack{};
                    attack.start(socket, o, pid);
                    phase = Phase::Holding;
                    phase_end = Clock::now() + secs(o.attack_hold);
                }
                break;
            case Phase::Holding:
                attack_max = std::max(attack_max, rss);
                if (now >= phase_end) {
                    attack.stop();
                    phase = Phase::Settling;
                    phase_end = now + secs(kSettle);
                    after_1s = -1;
                }
                break;
            case Phase::Settling: {
                attack_max = std::max(attack_max, rss);
                const double left = std::chrono::duration<double>(phase_end - now).count();
                if (after_1s < 0 && left <= kSettle - 1) {
                    after_1s = rss;
                }
                if (now >= phase_end) {
                    ++attacks;
                    const double gap = pool.peek().gap_mark_ms;
                    attack_gap_max = std::max(attack_gap_max, gap);
                    attack_rss_max = std::max(attack_rss_max, attack_max);
                    std::printf(
                        "attack %d at %.0f s: %u clients x %u ?STATUS; (%u refused), held %g s: "
                        "RSS %.1f MiB before, %.1f max, %.1f 1 s after, %.1f %g s after; "
                        "largest well-behaved gap %.1f ms\n",
                        attacks,
                        elapsed() - o.attack_hold - kSettle,
                        attack.connected,
                        o.attack_requests,
                        attack.refused,
                        o.attack_hold,
                        attack_before,
                        attack_max,
                        after_1s,
                        rss,
                        kSettle,
                        gap);
                    std::fflush(stdout);
                    phase = Phase::Idle;
                    attacking = false;
                    next_attack += secs(o.attack_every);
                }
                break;
            }
        }
        if (now >= next_report && Clock::now() < end) {
            report(std::to_string(static_cast<long>(elapsed())).c_str());
            next_report += secs(o.report_every);
        }
    }
    report("end");
    const double end_rss = mib(rss_kib(pid));
    const PoolStats p = pool.report();

    // Everybody leaves; the descriptors must come back to the count before the first client.
    replugger.stop();
    pool.stop();
    control.close();
    int end_fds = bench::fd_count(pid);
    for (int i = 0; i < 100 && end_fds > baseline_fds; ++i) {
        std::this_thread::sleep_for(50ms);
        end_fds = bench::fd_count(pid);
    }
    const bench::ProcStats last = bench::proc_stats(pid);
    const bool alive = daemon_alive(pid);
    ::kill(pid, SIGTERM);
    int wstatus = 0;
    ::waitpid(pid, &wstatus, 0);
    if (warm_rss < 0) {
        warm_rss = end_rss;
    }

    bool pass = true;
    const auto check = [&pass](bool ok, const std::string& what) {
        std::printf("  %-4s %s\n", ok ? "ok" : "FAIL", what.c_str());
        pass = pass && ok;
    };
    std::printf(
        "\n%d attacks (largest well-behaved gap during them %.1f ms, RSS max %.1f MiB); "
        "%u replugs; %llu samples to %zu well-behaved clients (%llu-%llu each); %llu "
        "connections; %llu flood requests, %llu answered, %llu ERROR\n",
        attacks,
        attack_gap_max,
        attack_rss_max,
        replugger.count(),
        static_cast<unsigned long long>(p.samples),
        pool.watchers(),
        static_cast<unsigned long long>(pool.watcher_samples().first),
        static_cast<unsigned long long>(pool.watcher_samples().second),
        static_cast<unsigned long long>(p.connects),
        static_cast<unsigned long long>(p.flood_requests),
        static_cast<unsigned long long>(p.flood_replies),
        static_cast<unsigned long long>(p.flood_errors));
    std::printf("thresholds:\n");
    char line[256];
    std::snprintf(line,
                  sizeof line,
                  "largest well-behaved sample gap %.1f ms net of the soak's own pauses (%.1f ms "
                  "as measured) <= %g ms",
                  p.gap_net_ms,
                  p.gap_ms,
                  o.max_gap_ms);
    check(p.gap_net_ms <= o.max_gap_ms, line);
    std::snprintf(line,
                  sizeof line,
                  "well-behaved samples lost %llu, interpolated %llu, out of order %llu (<= %llu)",
                  static_cast<unsigned long long>(p.lost),
                  static_cast<unsigned long long>(p.interpolated),
                  static_cast<unsigned long long>(p.out_of_order),
                  static_cast<unsigned long long>(o.max_lost));
    check(p.lost + p.interpolated + p.out_of_order <= o.max_lost, line);
    std::snprintf(line,
                  sizeof line,
                  "well-behaved clients disconnected: %llu",
                  static_cast<unsigned long long>(p.watcher_eofs));
    check(p.watcher_eofs == 0, line);
    const double peak = std::max(mib(last.hwm_kib), rss_max);
    std::snprintf(line, sizeof line, "peak RSS %.1f MiB < %g MiB", peak, o.max_rss_mib);
    check(peak < o.max_rss_mib, line);
    std::snprintf(line,
                  sizeof line,
                  "RSS flat: %.1f MiB at the end, %.1f MiB after the warm-up (slack %g MiB)",
                  end_rss,
                  warm_rss,
                  o.rss_slack_mib);
    check(end_rss <= warm_rss + o.rss_slack_mib, line);
    std::snprintf(line,
                  sizeof line,
                  "fds back to baseline: %d after the clients left, %d before",
                  end_fds,
                  baseline_fds);
    check(end_fds >= 0 && end_fds <= baseline_fds, line);
    check(alive, alive ? "zstard ran to the end" : "zstard died during the run");
    std::printf(
        "%s (zstard log: %s; load %s; the fake receiver's longest pause %.1f ms and lateness "
        "%.1f ms, the client thread's longest pause %.1f ms; zstard's longest read delay, bytes "
        "readable in the tty and unread, %.1f ms)\n",
        pass ? "PASS" : "FAIL",
        log.c_str(),
        loadavg().c_str(),
        p.stick_pause_ms,
        p.stick_late_ms,
        p.pause_ms,
        p.ready_unread_ms);
    if (!o.keep && pass) {
        std::error_code ec;
        std::filesystem::remove_all(dir, ec);
    }
    return pass ? 0 : 1;
}
