// Daemon benchmark: latency from the last byte of a frame written to the pty to the SAMPLE line
// a client receives (p50/p99), for 1 and 16 sensors and 1 and 100 clients; the same to the
// OpenIGTLink TRANSFORM of the frame's last sample, for 10 OpenIGTLink clients while the button
// is held; zstard's CPU per second of real-time streaming (1 sensor, 10 clients) without and
// with OpenIGTLink, and its memory. Runs the real zstard binary against a stick emulated here on
// a pty, in real time (30 radio periods per second).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <spawn.h>
#include <sys/epoll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include "zstar/fake/sources.hpp"
#include "zstar/fake/stick_emulator.hpp"
#include "zstar/sensors.hpp"
#include "zstar/version.hpp"

#include "daemon_harness.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>

namespace {
namespace fake = zstar::fake;
using zstar::bench::free_port;
using zstar::bench::now_s;
using zstar::bench::proc_stats;
using zstar::bench::ProcStats;
using zstar::bench::spawn_daemon;
using zstar::bench::stop_daemon;

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

/// The emulated stick on a pty master: answers the daemon, then writes one period every 33.3 ms
/// and notes when the last byte of each sensor's frame was written.
class BenchStick {
public:
    BenchStick(unsigned sensors,
               std::size_t max_periods,
               fake::SampleSource source = fake::constant_source())
        : sensors_(sensors)
        , written_(sensors) {
        termios tio{};
        cfmakeraw(&tio);
        if (::openpty(&master_, &slave_, name_, &tio, nullptr) != 0) {
            std::perror("openpty");
            std::exit(1);
        }
        for (auto& w : written_) {
            w.assign(max_periods, 0.0);
        }
        fake::StickConfig sc;
        sc.sensors = sensors;
        emulator_ = std::make_unique<fake::StickEmulator>(sc, std::move(source));
    }
    ~BenchStick() {
        stop_ = true;
        if (thread_.joinable()) {
            thread_.join();
        }
        ::close(master_);
        ::close(slave_);
    }
    [[nodiscard]] std::string path() const { return name_; }
    void start() {
        thread_ = std::thread([this] { run(); });
    }
    void stop() { stop_ = true; }
    [[nodiscard]] const std::vector<std::vector<double>>& written() const { return written_; }
    [[nodiscard]] std::size_t periods() const { return periods_; }

private:
    void run() {
        auto next = Clock::now();
        std::uint8_t buf[4096];
        while (!stop_) {
            pollfd p{master_, POLLIN, 0};
            const auto wait =
                std::chrono::duration_cast<std::chrono::milliseconds>(next - Clock::now());
            ::poll(&p,
                   1,
                   static_cast<int>(std::max<long long>(0, std::min<long long>(wait.count(), 5))));
            if ((p.revents & POLLIN) != 0) {
                const ssize_t n = ::read(master_, buf, sizeof buf);
                if (n > 0) {
                    const auto reply = emulator_->on_host_bytes({buf, static_cast<std::size_t>(n)});
                    write_all(reply.data(), reply.size());
                }
            }
            if (!emulator_->bursting()) {
                next = Clock::now();
                continue;
            }
            if (Clock::now() < next) {
                continue;
            }
            next += std::chrono::microseconds(33333);
            const auto period = emulator_->next_period();
            if (!period || periods_ >= written_[0].size()) {
                continue;
            }
            // Frames are written one by one: the time after each frame's last byte is its stamp.
            const auto& bytes = *period;
            std::size_t start = 0;
            for (unsigned s = 0; s < sensors_; ++s) {
                const auto end =
                    std::find(bytes.begin() + static_cast<std::ptrdiff_t>(start), bytes.end(), ']');
                const std::size_t stop = static_cast<std::size_t>(end - bytes.begin()) + 1;
                write_all(bytes.data() + start, stop - start);
                written_[s][periods_] = now_s();
                start = stop;
            }
            ++periods_;
        }
    }
    void write_all(const std::uint8_t* p, std::size_t n) {
        while (n > 0) {
            const ssize_t k = ::write(master_, p, n);
            if (k <= 0) {
                return;
            }
            p += k;
            n -= static_cast<std::size_t>(k);
        }
    }

    unsigned sensors_;
    int master_ = -1;
    int slave_ = -1;
    char name_[128] = {};
    std::unique_ptr<fake::StickEmulator> emulator_;
    std::vector<std::vector<double>> written_;
    std::atomic<bool> stop_{false};
    std::size_t periods_ = 0;
    std::thread thread_;
};

/// Clients watching samples, all served by one thread waiting on their sockets with epoll (as
/// many client processes would be by the kernel, without 100 threads competing for 2 cores).
/// Notes when each frame's last sample arrived at each client.
class ClientGroup {
public:
    ClientGroup(const std::string& socket,
                unsigned clients,
                unsigned sensors,
                std::size_t max_periods) {
        for (unsigned c = 0; c < clients; ++c) {
            Conn conn;
            conn.received.assign(sensors, std::vector<double>(max_periods, 0.0));
            conn.counts.assign(sensors, 0);
            conn.fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
            sockaddr_un a{};
            a.sun_family = AF_UNIX;
            std::strncpy(a.sun_path, socket.c_str(), sizeof a.sun_path - 1);
            if (::connect(conn.fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
                std::perror("connect");
                std::exit(1);
            }
            const std::string watch =
                "?WATCH={\"enable\":true,\"samples\":true,\"positions\":false};\n";
            static_cast<void>(::write(conn.fd, watch.data(), watch.size()));
            conns_.push_back(std::move(conn));
        }
        thread_ = std::thread([this] { run(); });
    }
    ~ClientGroup() {
        stop_ = true;
        thread_.join();
        for (auto& c : conns_) {
            ::close(c.fd);
        }
    }
    [[nodiscard]] std::size_t size() const { return conns_.size(); }
    [[nodiscard]] const std::vector<std::vector<double>>& received(std::size_t c) const {
        return conns_[c].received;
    }
    /// When each STROKE line arrived at client `c`.
    [[nodiscard]] const std::vector<double>& strokes(std::size_t c) const {
        return conns_[c].strokes;
    }

private:
    struct Conn {
        int fd = -1;
        std::string buffer;
        std::vector<std::vector<double>> received;
        std::vector<std::size_t> counts;
        std::vector<double> strokes;
    };
    void run() {
        // epoll, not poll: a wake-up costs the ready sockets only, not a scan of all of them.
        const int ep = ::epoll_create1(EPOLL_CLOEXEC);
        for (std::size_t i = 0; i < conns_.size(); ++i) {
            epoll_event ev{};
            ev.events = EPOLLIN;
            ev.data.u64 = i;
            ::epoll_ctl(ep, EPOLL_CTL_ADD, conns_[i].fd, &ev);
        }
        std::vector<epoll_event> ready(conns_.size());
        std::vector<double> stamps(conns_.size());
        std::vector<char> chunk(65536);
        while (!stop_) {
            const int k = ::epoll_wait(ep, ready.data(), static_cast<int>(ready.size()), 50);
            // Take in every ready socket first, then parse: one client's parsing must not delay
            // the next one's arrival time (separate client processes would not wait for each
            // other).
            for (int r = 0; r < k; ++r) {
                const std::size_t i = ready[static_cast<std::size_t>(r)].data.u64;
                Conn& c = conns_[i];
                const ssize_t n = ::recv(c.fd, chunk.data(), chunk.size(), MSG_DONTWAIT);
                stamps[i] = now_s();
                if (n > 0) {
                    c.buffer.append(chunk.data(), static_cast<std::size_t>(n));
                } else if (n == 0) {
                    ::epoll_ctl(ep, EPOLL_CTL_DEL, c.fd, nullptr);  // closed: stop watching
                }
            }
            for (int r = 0; r < k; ++r) {
                const std::size_t i = ready[static_cast<std::size_t>(r)].data.u64;
                Conn& c = conns_[i];
                std::size_t start = 0;
                for (std::size_t nl = c.buffer.find('\n'); nl != std::string::npos;
                     nl = c.buffer.find('\n', start)) {
                    on_line(c, std::string_view(c.buffer).substr(start, nl - start), stamps[i]);
                    start = nl + 1;
                }
                c.buffer.erase(0, start);
            }
        }
        ::close(ep);
    }
    static void on_line(Conn& c, std::string_view line, double t) {
        if (line.find("\"class\":\"STROKE\"") != std::string_view::npos) {
            c.strokes.push_back(t);
            return;
        }
        if (line.find("\"class\":\"SAMPLE\"") == std::string_view::npos) {
            return;
        }
        const auto at = line.find("\"sensor\":");
        if (at == std::string_view::npos) {
            return;
        }
        const auto sensor = static_cast<unsigned>(std::atoi(line.data() + at + 9));
        if (sensor >= c.counts.size()) {
            return;
        }
        const std::size_t k = c.counts[sensor]++;
        if (k % 4 == 3 && k / 4 < c.received[sensor].size()) {
            c.received[sensor][k / 4] = t;  // the frame's last sample: the whole frame is in
        }
    }
    std::vector<Conn> conns_;
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

/// A board at rest that holds the button: per cycle of kCycle samples, rest, then the button
/// held from kPress to kRelease (a long stroke: live positions, hence TRANSFORMs, all along).
constexpr std::size_t kCycle = 1200;
constexpr std::size_t kPress = 120;
constexpr std::size_t kRelease = 1080;
bool held(std::size_t sample) {
    const std::size_t i = sample % kCycle;
    return i >= kPress && i < kRelease;
}
fake::SampleSource held_button_source() {
    auto counts = std::make_shared<std::vector<std::size_t>>(zstar::kMaxSensors, 0);
    return [counts](unsigned sensor) -> std::optional<fake::SensorSample> {
        const std::size_t n = (*counts)[sensor % zstar::kMaxSensors]++;
        return fake::SensorSample{{0, 0, 63}, static_cast<std::uint8_t>(held(n) ? 1 : 0)};
    };
}

/// Short strokes for the STROKE latency: per cycle of kStrokeCycle samples (3 s) the button is
/// held from kStrokePress to kStrokeRelease (1 s), the board at rest throughout.
constexpr std::size_t kStrokeCycle = 360;
constexpr std::size_t kStrokePress = 60;
constexpr std::size_t kStrokeRelease = 180;
fake::SampleSource stroke_cycle_source() {
    auto count = std::make_shared<std::size_t>(0);
    return [count](unsigned) -> std::optional<fake::SensorSample> {
        const std::size_t i = (*count)++ % kStrokeCycle;
        const bool down = i >= kStrokePress && i < kStrokeRelease;
        return fake::SensorSample{{0, 0, 63}, static_cast<std::uint8_t>(down ? 1 : 0)};
    };
}

/// OpenIGTLink clients, one epoll thread, as ClientGroup. Notes when each TRANSFORM arrived.
class IgtlClientGroup {
public:
    IgtlClientGroup(std::uint16_t port, unsigned clients) {
        for (unsigned c = 0; c < clients; ++c) {
            Conn conn;
            conn.fd = ::socket(AF_INET, SOCK_STREAM, 0);
            sockaddr_in a{};
            a.sin_family = AF_INET;
            a.sin_port = htons(port);
            a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
            bool ok = false;
            for (int i = 0; i < 300 && !ok; ++i) {  // the daemon may still be starting
                ok = ::connect(conn.fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
                if (!ok) {
                    ::close(conn.fd);
                    conn.fd = ::socket(AF_INET, SOCK_STREAM, 0);
                    std::this_thread::sleep_for(10ms);
                }
            }
            if (!ok) {
                std::perror("connect (OpenIGTLink)");
                std::exit(1);
            }
            conns_.push_back(std::move(conn));
        }
        thread_ = std::thread([this] { run(); });
    }
    ~IgtlClientGroup() {
        stop_ = true;
        thread_.join();
        for (auto& c : conns_) {
            ::close(c.fd);
        }
    }
    [[nodiscard]] std::size_t size() const { return conns_.size(); }
    [[nodiscard]] const std::vector<double>& arrivals(std::size_t c) const {
        return conns_[c].arrivals;
    }

private:
    static constexpr std::size_t kHeader = 58;
    struct Conn {
        int fd = -1;
        std::string buffer;
        std::vector<double> arrivals;  ///< one per TRANSFORM
    };
    void run() {
        const int ep = ::epoll_create1(EPOLL_CLOEXEC);
        for (std::size_t i = 0; i < conns_.size(); ++i) {
            epoll_event ev{};
            ev.events = EPOLLIN;
            ev.data.u64 = i;
            ::epoll_ctl(ep, EPOLL_CTL_ADD, conns_[i].fd, &ev);
        }
        std::vector<epoll_event> ready(conns_.size());
        std::vector<double> stamps(conns_.size());
        std::vector<char> chunk(65536);
        while (!stop_) {
            const int k = ::epoll_wait(ep, ready.data(), static_cast<int>(ready.size()), 50);
            for (int r = 0; r < k; ++r) {
                const std::size_t i = ready[static_cast<std::size_t>(r)].data.u64;
                const ssize_t n = ::recv(conns_[i].fd, chunk.data(), chunk.size(), MSG_DONTWAIT);
                stamps[i] = now_s();
                if (n > 0) {
                    conns_[i].buffer.append(chunk.data(), static_cast<std::size_t>(n));
                } else if (n == 0) {
                    ::epoll_ctl(ep, EPOLL_CTL_DEL, conns_[i].fd, nullptr);
                }
            }
            for (int r = 0; r < k; ++r) {
                const std::size_t i = ready[static_cast<std::size_t>(r)].data.u64;
                Conn& c = conns_[i];
                std::size_t at = 0;
                // Header: version (2), type (12), device (20), time stamp (8), body size (8,
                // big-endian), CRC (8).
                while (c.buffer.size() - at >= kHeader) {
                    std::uint64_t body = 0;
                    for (int b = 0; b < 8; ++b) {
                        body = (body << 8) | static_cast<unsigned char>(
                                                 c.buffer[at + 42 + static_cast<std::size_t>(b)]);
                    }
                    if (c.buffer.size() - at < kHeader + body) {
                        break;
                    }
                    if (c.buffer.compare(at + 2, 9, "TRANSFORM") == 0) {
                        c.arrivals.push_back(stamps[i]);
                    }
                    at += kHeader + body;
                }
                c.buffer.erase(0, at);
            }
        }
        ::close(ep);
    }
    std::vector<Conn> conns_;
    std::atomic<bool> stop_{false};
    std::thread thread_;
};

struct Result {
    std::vector<double> latencies_ms;
    std::size_t missing = 0;
};

double percentile(std::vector<double> v, double p) {
    if (v.empty()) {
        return 0;
    }
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a bench: std::terminate prints what failed
int main(int argc, char** argv) {
    std::string zstard = "daemon/zstard";
    double seconds = 8;
    CLI::App app{"zstar-bench-daemon: zstard latency (pty write -> client SAMPLE), CPU and memory"};
    app.set_version_flag("--version", std::string("zstar-bench-daemon ") + zstar::kRelease);
    app.add_option("--zstard",
                   zstard,
                   "Path of the zstard binary (default: daemon/zstard, from the build dir)");
    app.add_option("--seconds", seconds, "Real-time seconds per scenario");
    std::vector<unsigned> sensor_counts{1, 16};
    std::vector<unsigned> client_counts{1, 100};
    bool skip_cpu = false;
    std::vector<unsigned> igtl_counts{10};
    bool skip_igtl = false;
    app.add_option("--igtl-clients", igtl_counts, "OpenIGTLink client counts (TRANSFORM latency)")
        ->check(CLI::Range(1, 128));
    app.add_flag("--no-igtl", skip_igtl, "Skip the OpenIGTLink scenarios");
    app.add_option("--sensors", sensor_counts, "Sensor counts to measure latency with")
        ->check(CLI::Range(1, static_cast<int>(zstar::kMaxSensors)));
    app.add_option("--clients", client_counts, "Client counts to measure latency with")
        ->check(CLI::Range(1, 256));  // zstard's default client limit
    app.add_flag("--no-cpu", skip_cpu, "Skip the CPU and memory scenario");
    bool skip_strokes = false;
    std::size_t stroke_count = 10;
    app.add_flag("--no-strokes", skip_strokes, "Skip the STROKE latency scenario");
    app.add_option("--strokes", stroke_count, "Strokes in the STROKE latency scenario (3 s each)")
        ->check(CLI::Range(1, 1000));
    CLI11_PARSE(app, argc, argv);
    if (::access(zstard.c_str(), X_OK) != 0) {
        std::fprintf(
            stderr,
            "zstar-bench-daemon: %s not found (run from the build directory or pass --zstard)\n",
            zstard.c_str());
        return 1;
    }
    ::signal(SIGPIPE, SIG_IGN);
    const std::string socket = "/tmp/zstar-bench-" + std::to_string(::getpid()) + ".sock";
    const auto periods = static_cast<std::size_t>(seconds * 30) + 60;
    std::printf(
        "latency: last byte of a frame written to the pty -> its last SAMPLE line at a client\n");
    std::printf("%8s %8s %10s %10s %10s %8s\n",
                "sensors",
                "clients",
                "p50 ms",
                "p99 ms",
                "max ms",
                "missing");
    for (const unsigned sensors : sensor_counts) {
        for (const unsigned nclients : client_counts) {
            BenchStick stick(sensors, periods);
            const pid_t pid = spawn_daemon(zstard, stick.path(), socket);
            auto clients = std::make_unique<ClientGroup>(socket, nclients, sensors, periods);
            stick.start();
            std::this_thread::sleep_for(std::chrono::duration<double>(seconds + 1.5));
            stick.stop();
            std::this_thread::sleep_for(200ms);
            Result r;
            const std::size_t used = stick.periods();
            for (std::size_t c = 0; c < clients->size(); ++c) {
                for (unsigned s = 0; s < sensors; ++s) {
                    // Skip the first second (start-up) and the last periods (may be in flight).
                    for (std::size_t k = 30; k + 3 < used; ++k) {
                        const double w = stick.written()[s][k];
                        const double rcv = clients->received(c)[s][k];
                        if (w > 0 && rcv > 0) {
                            r.latencies_ms.push_back((rcv - w) * 1e3);
                        } else {
                            ++r.missing;
                        }
                    }
                }
            }
            clients.reset();
            stop_daemon(pid);
            std::printf("%8u %8u %10.3f %10.3f %10.3f %8zu\n",
                        sensors,
                        nclients,
                        percentile(r.latencies_ms, 0.5),
                        percentile(r.latencies_ms, 0.99),
                        percentile(r.latencies_ms, 1.0),
                        r.missing);
        }
    }
    // OpenIGTLink: frame written -> the TRANSFORM of its last sample, while the button is held.
    // A frame's four samples give four TRANSFORMs in one burst; the burst's last arrival before
    // the next frame is written is that frame's. Frames at the press (debounce) are left out.
    if (!skip_igtl) {
        std::printf(
            "\nlatency: last byte of a frame written to the pty -> its last OpenIGTLink "
            "TRANSFORM at a client (button held)\n");
        std::printf("%8s %8s %10s %10s %10s %8s\n",
                    "sensors",
                    "igtl",
                    "p50 ms",
                    "p99 ms",
                    "max ms",
                    "missing");
        for (const unsigned nclients : igtl_counts) {
            BenchStick stick(1, periods, held_button_source());
            const std::uint16_t port = free_port();
            const pid_t pid = spawn_daemon(zstard, stick.path(), socket, port);
            auto clients = std::make_unique<IgtlClientGroup>(port, nclients);
            stick.start();
            std::this_thread::sleep_for(std::chrono::duration<double>(seconds + 1.5));
            stick.stop();
            std::this_thread::sleep_for(200ms);
            Result r;
            const std::size_t used = stick.periods();
            const auto& written = stick.written()[0];
            for (std::size_t c = 0; c < clients->size(); ++c) {
                const auto& arrivals = clients->arrivals(c);
                for (std::size_t k = 30; k + 3 < used; ++k) {
                    if (!held(4 * k - 8) || !held(4 * k + 3)) {
                        continue;
                    }
                    const double w = written[k];
                    const double next = written[k + 1] > 0 ? written[k + 1] : w + 0.0333;
                    auto it = std::lower_bound(arrivals.begin(), arrivals.end(), w);
                    double last = 0;
                    for (; it != arrivals.end() && *it < next; ++it) {
                        last = *it;
                    }
                    if (last > 0) {
                        r.latencies_ms.push_back((last - w) * 1e3);
                    } else {
                        ++r.missing;
                    }
                }
            }
            clients.reset();
            stop_daemon(pid);
            std::printf("%8u %8u %10.3f %10.3f %10.3f %8zu\n",
                        1U,
                        nclients,
                        percentile(r.latencies_ms, 0.5),
                        percentile(r.latencies_ms, 0.99),
                        percentile(r.latencies_ms, 1.0),
                        r.missing);
        }
    }
    // STROKE: the frame that completes the post-rest window after a release (post_rest_s,
    // 0.6 s = 72 samples at 120 Hz) written -> the STROKE line at a client. zstard solves the
    // stroke when that window is full, so this is its own delay (the target: 5 ms).
    if (!skip_strokes) {
        const double stroke_seconds =
            std::max(seconds, 3.0 * static_cast<double>(stroke_count) + 1.0);
        const auto stroke_periods = static_cast<std::size_t>(stroke_seconds * 30) + 60;
        BenchStick stick(1, stroke_periods, stroke_cycle_source());
        const pid_t pid = spawn_daemon(zstard, stick.path(), socket);
        auto clients = std::make_unique<ClientGroup>(socket, 10, 1, stroke_periods);
        stick.start();
        std::this_thread::sleep_for(std::chrono::duration<double>(stroke_seconds + 1.0));
        stick.stop();
        std::this_thread::sleep_for(200ms);
        constexpr std::size_t kPostRestSamples = 72;
        Result r;
        const std::size_t used = stick.periods();
        for (std::size_t c = 0; c < clients->size(); ++c) {
            const auto& arrivals = clients->strokes(c);
            for (std::size_t k = 0;; ++k) {
                const std::size_t last = k * kStrokeCycle + kStrokeRelease + kPostRestSamples - 1;
                const std::size_t frame = last / 4;
                if (frame + 3 >= used) {
                    break;
                }
                const double w = stick.written()[0][frame];
                if (k < arrivals.size() && w > 0) {
                    r.latencies_ms.push_back((arrivals[k] - w) * 1e3);
                } else {
                    ++r.missing;
                }
            }
        }
        clients.reset();
        stop_daemon(pid);
        std::printf(
            "\nlatency: the frame completing the 0.6 s post-rest window written -> the STROKE at "
            "a client\n");
        std::printf("%8s %8s %8s %10s %10s %10s %8s\n",
                    "sensors",
                    "clients",
                    "strokes",
                    "p50 ms",
                    "p99 ms",
                    "max ms",
                    "missing");
        std::printf("%8u %8u %8zu %10.3f %10.3f %10.3f %8zu\n",
                    1U,
                    10U,
                    r.latencies_ms.size() / 10,
                    percentile(r.latencies_ms, 0.5),
                    percentile(r.latencies_ms, 0.99),
                    percentile(r.latencies_ms, 1.0),
                    r.missing);
    }
    // CPU and memory at 1 sensor, 10 clients, over `seconds` of real-time streaming with the
    // button held most of the time (live positions computed); then the same run with 10
    // OpenIGTLink clients as well.
    if (!skip_cpu) {
        const auto run_cpu = [&](unsigned igtl_clients) {
            BenchStick stick(1, periods, held_button_source());
            const std::uint16_t port = igtl_clients > 0 ? free_port() : 0;
            const pid_t pid = spawn_daemon(zstard, stick.path(), socket, port);
            auto clients = std::make_unique<ClientGroup>(socket, 10, 1, periods);
            std::unique_ptr<IgtlClientGroup> igtl;
            if (igtl_clients > 0) {
                igtl = std::make_unique<IgtlClientGroup>(port, igtl_clients);
            }
            stick.start();
            std::this_thread::sleep_for(1s);
            const ProcStats a = proc_stats(pid);
            const auto t0 = Clock::now();
            std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
            const ProcStats b = proc_stats(pid);
            const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
            std::printf(
                "zstard, 1 sensor at 120 Hz, 10 clients watching samples, %2u OpenIGTLink "
                "clients: CPU %.2f %% of one core, RSS %.1f MiB (peak %.1f MiB)\n",
                igtl_clients,
                100.0 * (b.cpu_s - a.cpu_s) / wall,
                static_cast<double>(b.rss_kib) / 1024.0,
                static_cast<double>(b.hwm_kib) / 1024.0);
            stick.stop();
            igtl.reset();
            clients.reset();
            stop_daemon(pid);
            return 100.0 * (b.cpu_s - a.cpu_s) / wall;
        };
        std::printf("\n");
        const double without = run_cpu(0);
        if (!skip_igtl) {
            const double with = run_cpu(10);
            std::printf("OpenIGTLink (10 clients) adds %.2f %% of one core\n", with - without);
        }
    }
    return 0;
}
