// `zstarctl probe`: the I/O of the six steps (Find, Talk, Stream, Buttons, Still, Write).
//
// The port is opened as the driver opens it (SerialByteStream::open: raw mode, flock, TIOCEXCL)
// and then read and written with poll()/read()/write() on its descriptor, each call bounded by a
// deadline: the probe is a short sequential conversation, and a blocking loop with a deadline per
// step is what makes "every step bounded in time" easy to see. The stick's replies are checked by
// their bytes here; burst frames go through the driver's Framer, so the probe reads them as
// zstard will.
#include "probe.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <memory>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <system_error>
#include <utility>
#include <variant>
#include <vector>

#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include "zstar/driver/commands.hpp"
#include "zstar/driver/error.hpp"
#include "zstar/driver/framer.hpp"
#include "zstar/driver/receiver_config.hpp"
#include "zstar/driver/sample_decoder.hpp"
#include "zstar/driver/serial_byte_stream.hpp"

namespace zstar::ctl {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using Bytes = std::vector<std::uint8_t>;
using std::chrono::milliseconds;

/// A reply's time-out, as the driver's (ReceiverConfig::reply_timeout).
constexpr milliseconds kReplyTimeout{300};
/// After a time-out: the line is read on until it has been quiet this long (at most kLateBound),
/// so that a late reply (a loaded host, a slow stick) is taken as the answer it is instead of
/// being read as the next command's.
constexpr milliseconds kQuiet{150};
constexpr milliseconds kLateBound{600};
constexpr milliseconds kDrain{250};
/// The longest a wait goes without looking at the stop request (Ctrl-C).
constexpr milliseconds kStopPollInterval{100};
constexpr std::uint16_t kFreescaleVendorId =
    0x15A2;  // as driver/usb_locator.hpp (libusb-free here)
constexpr std::uint16_t kDefaultProductId = 0x0120;

std::string hex(std::span<const std::uint8_t> bytes, std::size_t max = 24) {
    std::string s;
    std::array<char, 4> b{};
    for (std::size_t i = 0; i < bytes.size() && i < max; ++i) {
        std::snprintf(b.data(), b.size(), "%s%02x", i == 0 ? "" : " ", unsigned{bytes[i]});
        s += b.data();
    }
    if (bytes.size() > max) {
        s += " ...";
    }
    return s;
}

std::string hex4(unsigned v) {
    std::array<char, 8> b{};
    std::snprintf(b.data(), b.size(), "%04x", v & 0xFFFFU);
    return b.data();
}

std::string fixed(double v, int digits) {
    std::ostringstream s;
    s << std::fixed << std::setprecision(digits) << v;
    return s.str();
}

/// The printed lines, and with --record also every byte, timestamped.
class Log {
public:
    explicit Log(Io& io)
        : io_(io)
        , t0_(Clock::now()) {}
    void line(const std::string& text) {
        io_.out << text << '\n' << std::flush;
        record_ << stamp() << "  " << text << '\n';
    }
    void step(const std::string& name) {
        io_.out << '\n';
        line("== " + name);
    }
    void verdict(bool ok, const std::string& text) {
        line(std::string(ok ? "  OK   " : "  FAIL ") + text);
    }
    void skipped(const std::string& text) { line("  SKIP " + text); }
    void bytes(const char* direction, std::span<const std::uint8_t> b) {
        if (!b.empty()) {
            record_ << stamp() << ' ' << direction << ' ' << hex(b, 4096) << '\n';
        }
    }
    /// The configuration written (to stdout or --out), each line marked "|" in the record.
    void config(const std::string& text) {
        std::istringstream lines(text);
        for (std::string l; std::getline(lines, l);) {
            record_ << stamp() << " | " << l << '\n';
        }
    }
    [[nodiscard]] std::string recorded() const { return record_.str(); }

private:
    std::string stamp() const {
        const auto ms = std::chrono::duration_cast<milliseconds>(Clock::now() - t0_).count();
        return "+" + fixed(static_cast<double>(ms) / 1000.0, 3);
    }
    Io& io_;
    Clock::time_point t0_;
    std::ostringstream record_;
};

/// Whether `reply` is the whole answer to `command`: its length, and a first byte that the
/// driver's encoder allows.
bool answers(const driver::Command& command, const Bytes& reply) {
    return !reply.empty() && reply.size() == command.reply.length &&
           (command.reply.first_bytes.none() || command.reply.first_bytes.test(reply[0]));
}

/// The tty, opened as the driver opens it; blocking reads with deadlines on its descriptor.
///
/// How a conversation can end early, each its own verdict: the receiver hung up (POLLHUP without
/// data, end of file, EIO, ENXIO or ENODEV: the tty of an unplugged stick), another I/O error,
/// or the user asked to stop (`stop`, polled at least every 100 ms inside every wait). A
/// receiver that takes no bytes (a write still blocked after 250 ms) has not gone away: that is
/// "no answer", and the port stays usable.
class Port {
public:
    Port(boost::asio::io_context& io,
         const std::string& path,
         std::error_code& ec,
         Log& log,
         std::function<bool()> stop,
         std::function<bool(int fd)> assert_modem_lines)
        : stream_(driver::SerialByteStream::open(io.get_executor(), path, {}, ec))
        , log_(log)
        , stop_(std::move(stop))
        , assert_modem_lines_(std::move(assert_modem_lines)) {}
    [[nodiscard]] bool hung_up() const { return hung_up_; }
    [[nodiscard]] bool interrupted() const { return interrupted_; }
    [[nodiscard]] const std::error_code& error() const { return error_; }
    /// The conversation is over: hung up, failed or interrupted.
    [[nodiscard]] bool gone() const { return hung_up_ || interrupted_ || error_; }
    /// A write was still blocked after 250 ms (since the last write that went through).
    [[nodiscard]] bool write_stalled() const { return write_stalled_; }

    bool write(std::span<const std::uint8_t> bytes) {
        log_.bytes(">", bytes);
        std::size_t done = 0;
        const Clock::time_point deadline = Clock::now() + kReplyTimeout;
        while (done < bytes.size() && !gone() && !check_stop()) {
            const ssize_t n = ::write(fd(), bytes.data() + done, bytes.size() - done);
            if (n > 0) {
                done += static_cast<std::size_t>(n);
            } else if (n == 0 || errno == EAGAIN || errno == EINTR) {
                if (Clock::now() >= deadline) {
                    write_stalled_ = true;
                    return false;
                }
                wait(POLLOUT, milliseconds(10));
            } else {
                failed(errno);
            }
        }
        write_stalled_ = write_stalled_ && done < bytes.size();
        return done == bytes.size();
    }

    /// Reads until `want` bytes came (0: until the deadline) or the time is up.
    Bytes read(std::size_t want, milliseconds timeout) {
        Bytes out;
        const Clock::time_point deadline = Clock::now() + timeout;
        while (!gone() && !check_stop() && (want == 0 || out.size() < want)) {
            const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
            if (left.count() <= 0) {
                break;
            }
            if (!wait(POLLIN, std::min(left, kStopPollInterval))) {
                continue;
            }
            std::array<std::uint8_t, 4096> buf{};
            const std::size_t room =
                want == 0 ? buf.size() : std::min(buf.size(), want - out.size());
            const ssize_t n = ::read(fd(), buf.data(), room);
            if (n > 0) {
                out.insert(out.end(), buf.begin(), buf.begin() + n);
            } else if (n == 0) {
                hung_up_ = true;  // end of file: what a hung-up tty reads
            } else if (errno != EAGAIN && errno != EINTR) {
                failed(errno);
            }
        }
        log_.bytes("<", out);
        return out;
    }

    /// Sends a command, the input flushed first (so that a reply is told from what came before).
    bool send(const driver::Command& command) {
        static_cast<void>(::tcflush(fd(), TCIFLUSH));
        return write(command.wire());
    }

    /// A command and its reply, of the length the driver's encoder gives (fewer on time-out).
    ///
    /// Late replies (a loaded host, a slow stick) must not be read as another command's:
    /// - a reply cut short by the time-out is waited for until the line is quiet (kQuiet, at most
    ///   kLateBound), so nothing of it is left for the next command;
    /// - a command that got no answer (nothing, or bytes that are not its reply: perhaps a late
    ///   reply to the command before) is sent once more, after the line went quiet;
    /// - if that second try is answered, the answer may be the first try's, the second's still
    ///   on its way: the line is read on until it has been quiet for as long as the two tries
    ///   were apart.
    Bytes ask(const driver::Command& command) {
        Bytes reply;
        Clock::time_point first_sent{};
        for (int attempt = 0; attempt < 2; ++attempt) {
            const Clock::time_point sent = Clock::now();
            if (!send(command)) {
                return {};
            }
            reply = read(command.reply.length, kReplyTimeout);
            if (gone()) {
                return reply;
            }
            if (reply.size() < command.reply.length) {
                const Bytes late = read_until_quiet(kQuiet);
                late_replies_ += late.empty() ? 0U : 1U;
                reply.insert(reply.end(), late.begin(), late.end());
            } else if (!answers(command, reply)) {
                static_cast<void>(read_until_quiet(kQuiet));
            }
            if (attempt == 0) {
                first_sent = sent;
            }
            // (a line that never went quiet babbles: trying again would not help)
            if (answers(command, reply) || gone() || !quiet_) {
                if (attempt == 1) {
                    static_cast<void>(read_until_quiet(
                        std::chrono::duration_cast<milliseconds>(sent - first_sent)));
                }
                break;
            }
        }
        return reply;
    }

    /// After a `x` (stop burst): the frames in flight and the `X` reply, however late.
    void drain() {
        static_cast<void>(read(0, kDrain));
        static_cast<void>(read_until_quiet(kQuiet));
    }

    /// Reads until nothing came for `quiet` (or kLateBound passed: then quiet_ is false).
    Bytes read_until_quiet(milliseconds quiet) {
        Bytes out;
        const Clock::time_point bound = Clock::now() + kLateBound;
        quiet_ = false;
        while (!gone() && Clock::now() < bound) {
            const Bytes got = read(0, quiet);
            if (got.empty()) {
                quiet_ = true;
                break;
            }
            out.insert(out.end(), got.begin(), got.end());
        }
        return out;
    }

    /// Replies that came after their time-out (said in the Talk step's verdict).
    [[nodiscard]] unsigned late_replies() const { return late_replies_; }

    /// Asserts DTR and RTS (a real ttyACM has them up after open already; a pty has no lines).
    bool raise_modem_lines() {
        if (assert_modem_lines_) {
            return assert_modem_lines_(fd());
        }
        int lines = TIOCM_DTR | TIOCM_RTS;
        return ::ioctl(fd(), TIOCMBIS, &lines) == 0;
    }

private:
    int fd() const { return stream_->native_handle(); }
    bool check_stop() {
        if (!interrupted_ && stop_ && stop_()) {
            interrupted_ = true;
        }
        return interrupted_;
    }
    void failed(int err) {
        if (err == EIO || err == ENXIO || err == ENODEV) {
            hung_up_ = true;  // the tty of a receiver that was unplugged
        } else {
            error_ = std::error_code(err, std::system_category());
        }
    }
    /// Whether the port is ready for `events`; POLLERR lets the read or write that follows
    /// report its errno.
    bool wait(short events, milliseconds timeout) {
        pollfd p{fd(), events, 0};
        const int r = ::poll(&p, 1, static_cast<int>(std::max<long>(0, timeout.count())));
        if (r <= 0) {
            return false;  // time-out, or EINTR (Ctrl-C): the caller's loop checks the stop
        }
        if ((p.revents & POLLNVAL) != 0) {
            error_ = std::make_error_code(std::errc::bad_file_descriptor);
            return false;
        }
        if ((p.revents & POLLHUP) != 0 && (p.revents & POLLIN) == 0) {
            hung_up_ = true;
            return false;
        }
        return true;
    }

    std::unique_ptr<driver::SerialByteStream> stream_;
    Log& log_;
    std::function<bool()> stop_;
    std::function<bool(int fd)> assert_modem_lines_;
    bool hung_up_ = false;
    bool interrupted_ = false;
    bool write_stalled_ = false;
    unsigned late_replies_ = 0;
    bool quiet_ = true;  ///< the last read_until_quiet found the line quiet
    std::error_code error_;
};

/// A reply as the driver's parsers take it.
driver::Reply to_reply(const Bytes& bytes) {
    driver::Reply r;
    r.size = static_cast<std::uint8_t>(std::min(bytes.size(), r.bytes.size()));
    std::copy_n(bytes.begin(), r.size, r.bytes.begin());
    return r;
}

/// Lines typed at the keyboard, read without blocking: poll() first, then read() only what is
/// there, so a partial line (no Enter yet) never holds a step past its time-out. End of input
/// (stdin from /dev/null, a closed pipe) is no answer: it stops the reading, and skips nothing.
class Keyboard {
public:
    explicit Keyboard(int fd)
        : fd_(fd) {}
    /// True once per Enter typed (typed ahead or now).
    bool line_entered() {
        while (lines_ == 0 && fd_ >= 0) {
            pollfd p{fd_, POLLIN, 0};
            if (::poll(&p, 1, 0) != 1) {
                break;
            }
            std::array<char, 256> buf{};
            const ssize_t n = ::read(fd_, buf.data(), buf.size());
            if (n < 0 && (errno == EINTR || errno == EAGAIN)) {
                break;
            }
            if (n <= 0) {
                fd_ = -1;
                break;
            }
            lines_ += static_cast<unsigned>(std::count(buf.begin(), buf.begin() + n, '\n'));
        }
        if (lines_ == 0) {
            return false;
        }
        --lines_;
        return true;
    }

private:
    int fd_;
    unsigned lines_ = 0;
};

// --- Find ----------------------------------------------------------------------------------

struct Candidate {
    std::string tty;        ///< /dev/ttyACM0
    std::string by_id;      ///< /dev/serial/by-id/... or ""
    std::uint16_t vid = 0;  ///< 0: not a USB device we could read
    std::uint16_t pid = 0;
    std::string serial;
    std::string port_path;  ///< 1-2.3
    std::string product;
};

std::optional<std::string> read_attr(const fs::path& p) {
    std::ifstream in(p);
    std::string s;
    if (!in || !std::getline(in, s)) {
        return std::nullopt;
    }
    return s;
}

std::uint16_t hex_attr(const fs::path& p) {
    const auto s = read_attr(p);
    return s ? static_cast<std::uint16_t>(std::strtoul(s->c_str(), nullptr, 16)) : 0;
}

/// Every CDC-ACM tty and every Freescale USB device (any product ID), from sysfs.
std::vector<Candidate> find_candidates(const ProbeOptions& o) {
    std::vector<Candidate> out;
    std::error_code ec;
    const fs::path tty_class = fs::path(o.sysfs_root) / "class/tty";
    std::vector<std::string> usb_with_tty;
    for (const auto& entry : fs::directory_iterator(tty_class, ec)) {
        const std::string name = entry.path().filename().string();
        if (name.rfind("ttyACM", 0) != 0) {
            continue;
        }
        Candidate c;
        c.tty = o.dev_root + "/" + name;
        // device -> the interface (1-2:1.0); its parent is the USB device (1-2). Without a
        // `device` link (umockdev's test beds make none) the class entry itself leads into the
        // interface, as it does in the kernel's sysfs: .../1-2/1-2:1.0/tty/ttyACM0.
        fs::path iface = fs::canonical(entry.path() / "device", ec);
        if (ec) {
            ec.clear();
            const fs::path node = fs::canonical(entry.path(), ec);
            if (!ec && node.parent_path().filename() == "tty") {
                iface = node.parent_path().parent_path();
            } else if (!ec) {
                ec = std::make_error_code(std::errc::no_such_device);
            }
        }
        if (!ec) {
            const fs::path usb = iface.parent_path();
            c.vid = hex_attr(usb / "idVendor");
            c.pid = hex_attr(usb / "idProduct");
            c.serial = read_attr(usb / "serial").value_or("");
            c.product = read_attr(usb / "product").value_or("");
            c.port_path = usb.filename().string();
            usb_with_tty.push_back(c.port_path);
        }
        ec.clear();
        out.push_back(c);
    }
    ec.clear();
    for (const auto& entry :
         fs::directory_iterator(fs::path(o.sysfs_root) / "bus/usb/devices", ec)) {
        const fs::path dev = fs::canonical(entry.path(), ec);
        if (ec) {
            ec.clear();
            continue;
        }
        if (hex_attr(dev / "idVendor") != kFreescaleVendorId) {
            continue;
        }
        const std::string port = dev.filename().string();
        if (std::find(usb_with_tty.begin(), usb_with_tty.end(), port) != usb_with_tty.end()) {
            continue;
        }
        Candidate c;  // a Freescale device without a tty: cdc_acm not bound (or not CDC at all)
        c.vid = kFreescaleVendorId;
        c.pid = hex_attr(dev / "idProduct");
        c.serial = read_attr(dev / "serial").value_or("");
        c.product = read_attr(dev / "product").value_or("");
        c.port_path = port;
        out.push_back(c);
    }
    ec.clear();
    for (const auto& entry : fs::directory_iterator(fs::path(o.dev_root) / "serial/by-id", ec)) {
        const fs::path target = fs::weakly_canonical(entry.path(), ec);
        for (Candidate& c : out) {
            if (!c.tty.empty() && target == fs::path(c.tty)) {
                c.by_id = entry.path().string();
            }
        }
        ec.clear();
    }
    // Freescale first, then by tty name: the choice of `auto` is stable.
    std::stable_sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) {
        const bool fa = a.vid == kFreescaleVendorId;
        const bool fb = b.vid == kFreescaleVendorId;
        return fa != fb ? fa : a.tty < b.tty;
    });
    return out;
}

std::string udev_rule(std::uint16_t pid) {
    return "SUBSYSTEMS==\"usb\", ATTRS{idVendor}==\"15a2\", ATTRS{idProduct}==\"" + hex4(pid) +
           "\", GROUP=\"zstar-dev\", MODE=\"0660\", SYMLINK+=\"zstar3\", "
           "ENV{ID_MM_DEVICE_IGNORE}=\"1\", TAG+=\"systemd\"";
}

/// Why this user may not open `path`, in words (not errno text).
void explain_permission(Log& log, const std::string& path) {
    log.verdict(false, "permission denied opening " + path);
    log.line("  Your user may not open the receiver's tty. Either:");
    log.line("   - install the udev rule (systemd/70-zstar3.rules, with the product ID this probe");
    log.line("     reports) and add yourself to its group: sudo usermod -aG zstar-dev $USER, or");
    log.line("   - join the tty's current group (ls -l " + path + ", usually dialout):");
    log.line("     sudo usermod -aG dialout $USER");
    log.line("  then log out and in again (group changes apply to new sessions), and re-run.");
}

// --- Talk / Stream ----------------------------------------------------------------------------

struct Dialect {
    bool ascii_index = false;
    bool mask_msb_first = true;
    [[nodiscard]] driver::IndexEncoding encoding() const {
        return ascii_index ? driver::IndexEncoding::Ascii : driver::IndexEncoding::Raw;
    }
};

/// The 8-bit (`R`) or 16-bit (`r`, answered with `z` or `Z`) handshake, as the driver sends it.
driver::Command select_mode(bool mode16) {
    driver::ReceiverConfig config;
    config.mode16 = mode16;
    config.r_replies = "zZ";
    return driver::command::select_mode(config);
}

/// Bursts with `mask` for `duration` and returns the frames (the stick is stopped again).
std::vector<ProbeFrame> burst(Port& port,
                              std::uint16_t mask,
                              bool msb_first,
                              milliseconds duration) {
    static_cast<void>(port.send(driver::command::start_burst(mask, msb_first)));
    driver::FramerConfig fc;
    fc.strict_manage_byte = false;  // the probe counts the frames whose manage byte disagrees
    driver::Framer framer(fc);
    std::vector<ProbeFrame> frames;
    const Clock::time_point start = Clock::now();
    const Clock::time_point deadline = start + duration;
    while (!port.gone() && Clock::now() < deadline) {
        const Bytes got =
            port.read(0,
                      std::min(milliseconds(100),
                               std::chrono::duration_cast<milliseconds>(deadline - Clock::now())));
        const double arrival = std::chrono::duration<double>(Clock::now() - start).count();
        framer.feed(std::span<const std::uint8_t>(got));
        while (auto f = framer.next()) {
            if (const auto* b = std::get_if<driver::BurstFrame>(&*f)) {
                ProbeFrame p;
                p.sensor = b->sensor;
                p.ticks = b->ticks;
                p.manage = b->manage;
                p.mode16 = b->mode16;
                p.samples = b->sample_count;
                p.status = b->frame_status;
                p.arrival_s = arrival;
                for (unsigned i = 0; i < b->sample_count; ++i) {
                    p.counts.push_back(b->samples.at(i).counts);
                }
                frames.push_back(std::move(p));
            }
        }
    }
    static_cast<void>(port.write(driver::command::stop_burst().wire()));
    port.drain();  // what was in flight after the stop, and the X reply
    return frames;
}

ProbeCalibration to_probe(const driver::AxisCalibration& k) {
    ProbeCalibration p;
    for (std::size_t a = 0; a < 3; ++a) {
        p.zero_g.at(a) = k.zero_g.at(a);
        p.one_g.at(a) = k.one_g.at(a);
    }
    return p;
}

/// A `K` reply read as zstard reads it (driver::parse_calibration): nullopt where zstard rejects
/// it (wrong echo letters, wrong length, an axis whose 0 g and 1 g are equal).
std::optional<ProbeCalibration> parse_k(const Bytes& reply, bool mode16) {
    const auto k = driver::parse_calibration(to_reply(reply), mode16);
    if (!k || reply.size() != driver::command::calibration(mode16).reply.length) {
        return std::nullopt;
    }
    return to_probe(*k);
}

std::string sensors_text(std::uint16_t mask) {
    std::string s;
    for (unsigned i = 0; i < 16; ++i) {
        if (((mask >> i) & 1U) != 0U) {
            s += (s.empty() ? "" : ",") + std::to_string(i);
        }
    }
    return s.empty() ? "none" : s;
}

class Probe {
public:
    Probe(const ProbeOptions& o, Io& io)
        : o_(o)
        , io_(io)
        , log_(io) {}

    int run() {
        const int rc = steps();
        if (!o_.record.empty()) {
            std::ofstream rec(o_.record, std::ios::trunc);
            rec << log_.recorded();
            if (!rec) {
                io_.err << "zstarctl probe: cannot write " << o_.record << '\n';
            }
        }
        io_.out << '\n';
        log_.line("probe: exit " + std::to_string(rc));
        return rc;
    }

private:
    int steps() {
        // Ctrl-C is looked at after every step as well as inside every wait of the port: a
        // step that ends early because of it must not be mistaken for a receiver that failed.
        const auto step_done = [this](int rc) {
            return io_.stop_requested() ? interrupted() : rc;
        };
        if (int rc = step_done(find()); rc != kProbeOk) {
            return rc;
        }
        std::error_code ec;
        port_ = std::make_unique<Port>(
            io_context_, path_, ec, log_, io_.stop_requested, o_.assert_modem_lines);
        if (ec) {
            return open_failed(ec);
        }
        for (int (Probe::*step)() :
             {&Probe::talk, &Probe::stream, &Probe::buttons, &Probe::still}) {
            if (int rc = step_done((this->*step)()); rc != kProbeOk) {
                return rc;
            }
        }
        return step_done(write());
    }

    /// The port's conversation ended early: interrupted, hung up, or another I/O error.
    int lost() {
        if (port_->interrupted()) {
            return interrupted();
        }
        if (port_->error()) {
            log_.verdict(false, "I/O error on " + path_ + ": " + port_->error().message());
            return kProbeFailed;
        }
        log_.verdict(
            false, "the receiver went away (the tty hung up): re-plug it and run the probe again");
        return kProbeHungUp;
    }

    int interrupted() {
        log_.verdict(false, "interrupted (Ctrl-C): stopped, no configuration written");
        return kProbeInterrupted;
    }

    /// A step the configuration depends on failed: said again at the end, and exit 8.
    void check_failed(const std::string& what) { failed_checks_.push_back(what); }

    int find() {
        log_.step("1/6 Find");
        const std::vector<Candidate> all = find_candidates(o_);
        for (const Candidate& c : all) {
            std::string l = "  " + (c.tty.empty() ? std::string("(no tty)") : c.tty);
            if (c.vid != 0) {
                l += "  usb " + hex4(c.vid) + ":" + hex4(c.pid) + " at " + c.port_path;
            }
            if (!c.serial.empty()) {
                l += "  serial " + c.serial;
            }
            if (!c.product.empty()) {
                l += "  \"" + c.product + "\"";
            }
            log_.line(l);
            if (!c.by_id.empty()) {
                log_.line("      " + c.by_id);
            }
            if (c.vid == kFreescaleVendorId) {
                if (c.pid == kDefaultProductId) {
                    log_.line(
                        "      Freescale, product 0120: `--device auto` picks it with the default "
                        "config");
                } else {
                    log_.line("      Freescale with product " + hex4(c.pid) +
                              ": `auto` does not pick it by default; add to the config:");
                    log_.line("        [daemon] usb_product_ids = 0x" + hex4(c.pid));
                    log_.line("      and in the udev rule (systemd/70-zstar3.rules):");
                    log_.line("        " + udev_rule(c.pid));
                }
                if (c.tty.empty()) {
                    log_.line(
                        "      it has no tty: the cdc_acm driver did not bind (dmesg | tail)");
                }
            }
        }
        if (o_.device != "auto") {
            path_ = o_.device;
            for (const Candidate& c : all) {
                if (c.tty == path_ || c.by_id == path_) {
                    pid_ = c.vid == kFreescaleVendorId ? std::optional(c.pid) : std::nullopt;
                }
            }
            std::error_code ec;
            const bool exists = fs::exists(path_, ec);
            if (ec == std::errc::permission_denied) {
                // a folder on the way that this user may not search: the tty may well be there
                explain_permission(log_, path_);
                log_.line("  (here a folder on the way to it is closed to you: ls -ld " +
                          fs::path(path_).parent_path().string() + ")");
                return kProbePermission;
            }
            if (!exists) {
                log_.verdict(false, path_ + " does not exist (is the receiver plugged in?)");
                return kProbeNoDevice;
            }
            log_.verdict(true, "using " + path_ + " (--device)");
            return kProbeOk;
        }
        for (const Candidate& c : all) {
            if (!c.tty.empty()) {
                path_ = c.tty;
                pid_ = c.vid == kFreescaleVendorId ? std::optional(c.pid) : std::nullopt;
                // zstard's `auto` finds only Freescale devices: another tty must be named in
                // the config, by its stable /dev/serial/by-id link where there is one.
                if (c.vid != kFreescaleVendorId) {
                    auto_device_ = c.by_id.empty() ? c.tty : c.by_id;
                }
                log_.verdict(
                    true,
                    "using " + path_ +
                        (c.vid == kFreescaleVendorId ? " (Freescale)"
                                                     : " (the only CDC-ACM tty; not Freescale)"));
                return kProbeOk;
            }
        }
        log_.verdict(false,
                     all.empty()
                         ? "no CDC-ACM tty and no Freescale USB device: plug the receiver in "
                           "(lsusb should list 15a2:...)"
                         : "no candidate has a tty node");
        return kProbeNoDevice;
    }

    int open_failed(const std::error_code& ec) {
        log_.step("2/6 Talk");
        if (ec == driver::make_error_code(driver::Errc::PortBusy) ||
            ec == std::errc::device_or_resource_busy) {
            log_.verdict(false, path_ + " is in use by another program (zstard?)");
            log_.line("  The probe must talk to the receiver alone. Stop zstard first:");
            log_.line(
                "    sudo systemctl stop zstard      (and zstard.socket if socket-activated)");
            log_.line("  run the probe, then start it again: sudo systemctl start zstard");
            return kProbeBusy;
        }
        if (ec == std::errc::permission_denied || ec == std::errc::operation_not_permitted) {
            explain_permission(log_, path_);
            return kProbePermission;
        }
        if (ec == std::errc::no_such_file_or_directory || ec == std::errc::no_such_device ||
            ec == std::errc::no_such_device_or_address) {
            log_.verdict(false, path_ + " vanished before it could be opened");
            return kProbeNoDevice;
        }
        log_.verdict(false, "cannot open " + path_ + ": " + ec.message());
        return kProbeFailed;
    }

    /// No answer to `C`: silence, bytes that are no answer, or a port that takes no bytes.
    int no_answer() {
        if (port_->write_stalled()) {
            log_.verdict(false,
                         "no answer: the receiver takes no bytes (a write to " + path_ +
                             " was still blocked after " + std::to_string(kReplyTimeout.count()) +
                             " ms)");
            log_.line(
                "  Its USB endpoint is stuck or flow control holds the output: re-plug it and "
                "retry.");
            return kProbeNoAnswer;
        }
        const Bytes noise = port_->read(0, milliseconds(1000));
        if (port_->gone()) {
            return lost();
        }
        if (noise.empty()) {
            log_.verdict(false,
                         "no answer at all: nothing came back in 1 s to C, x or R (with and "
                         "without DTR/RTS)");
            log_.line(
                "  Is this the receiver? (the Find step lists the candidates); re-plug it and "
                "retry.");
        } else {
            log_.verdict(
                false,
                std::to_string(noise.size()) +
                    " bytes came back but none is an answer the protocol knows: " + hex(noise, 16));
            log_.line(
                "  This is not a ZSTAR3 receiver, or it speaks a protocol the probe does not know");
            log_.line("  (run with --record FILE and attach FILE to a bug report).");
        }
        return kProbeNoAnswer;
    }

    int talk() {
        namespace command = driver::command;
        log_.step("2/6 Talk");
        static_cast<void>(port_->write(command::stop_burst().wire()));
        port_->drain();
        const driver::Command hello = command::hello();
        Bytes c = port_->ask(hello);
        if (!answers(hello, c) && !port_->gone()) {
            const bool lines = port_->raise_modem_lines();
            log_.line(std::string("  no reply to C; ") +
                      (lines ? "asserted DTR and RTS, trying again"
                             : "DTR/RTS cannot be set on this port"));
            c = lines ? port_->ask(hello) : Bytes{};
            if (answers(hello, c)) {
                log_.line(
                    "  it answers only with DTR/RTS asserted (the kernel asserts them on open of a "
                    "ttyACM)");
            }
        }
        if (port_->gone()) {
            return lost();
        }
        if (!answers(hello, c)) {
            return no_answer();
        }
        log_.line("  C -> c (hello)");
        const driver::Command mode8 = select_mode(false);
        const Bytes r8 = port_->ask(mode8);
        log_.line(answers(mode8, r8) ? "  R -> N (8-bit mode)" : "  R: no N (" + hex(r8) + ")");
        const driver::Command connected = command::read_connected();
        const Bytes n = port_->ask(connected);
        if (!answers(connected, n)) {
            if (port_->gone()) {
                return lost();
            }
            log_.verdict(false, "n (connected sensors) got no 3-byte reply: " + hex(n));
            return kProbeNoAnswer;
        }
        const std::uint16_t msb = driver::decode_mask(n[1], n[2], true);
        const std::uint16_t lsb = driver::decode_mask(n[1], n[2], false);
        log_.line("  n -> " + hex(n) + ": sensors " + sensors_text(msb) + " (mask MSB first) or " +
                  sensors_text(lsb) + " (LSB first)");
        if (msb == 0) {
            log_.verdict(false, "no sensor is connected: switch the pen on (move it) and retry");
            return kProbeNoAnswer;
        }
        // Index encoding: raw first (the default; a raw stick masks ASCII digits, an ASCII stick
        // ignores raw bytes), then ASCII.
        const auto first = static_cast<std::uint8_t>(std::countr_zero(msb));
        const driver::Command raw_focus = command::focus(first, driver::IndexEncoding::Raw);
        if (answers(raw_focus, port_->ask(raw_focus))) {
            log_.line("  N " + std::to_string(first) + " (raw index) -> answered");
        } else {
            const driver::Command ascii_focus = command::focus(first, driver::IndexEncoding::Ascii);
            const std::string digit(1, static_cast<char>(ascii_focus.bytes[1]));
            if (answers(ascii_focus, port_->ask(ascii_focus))) {
                dialect_.ascii_index = true;
                findings_.ascii_index = true;
                findings_.index_why =
                    "N with a raw index got no reply; N '" + digit + "' (ASCII) was answered";
                log_.line("  N with a raw index: no reply; with ASCII '" + digit + "' -> answered");
            } else {
                log_.line("  N: no reply with a raw or an ASCII index; keeping raw");
            }
        }
        if (port_->gone()) {
            return lost();
        }
        // Mask byte order: the order whose X mask makes exactly those sensors burst.
        if (msb == lsb) {
            mask_ = msb;
            log_.line("  mask " + hex4(msb) + " reads the same in both byte orders");
        } else {
            bool decided = false;
            for (const bool order : {true, false}) {
                const std::uint16_t mask = order ? msb : lsb;
                const std::vector<ProbeFrame> frames =
                    burst(*port_, mask, order, milliseconds(500));
                if (port_->gone()) {
                    return lost();
                }
                const StreamStats st = analyse_stream(frames);
                log_.line(std::string("  X with the mask ") + (order ? "MSB" : "LSB") +
                          " first: sensors " + sensors_text(st.sensors_seen) + " burst");
                if (st.frames > 0 && st.sensors_seen == mask) {
                    mask_ = mask;
                    dialect_.mask_msb_first = order;
                    findings_.mask_msb_first = order;
                    findings_.mask_why = "n answered " + hex(n) +
                                         "; X with the mask LSB first made sensors " +
                                         sensors_text(mask) + " burst, MSB first did not";
                    decided = true;
                    break;
                }
            }
            if (!decided) {
                mask_ = msb;
                log_.line(
                    "  neither byte order made exactly the connected sensors burst; keeping MSB "
                    "first");
            }
        }
        log_.line("  mask byte order: " +
                  std::string(dialect_.mask_msb_first ? "MSB first (default)" : "LSB first"));
        // Identification and calibration of every sensor, each `K` read as zstard reads it
        const driver::Command identify = command::identify();
        for (unsigned s = 0; s < 16 && !port_->gone(); ++s) {
            if (((mask_ >> s) & 1U) == 0U) {
                continue;
            }
            const auto sensor = static_cast<std::uint8_t>(s);
            static_cast<void>(port_->ask(command::focus(sensor, dialect_.encoding())));
            const Bytes w = port_->ask(identify);
            const Bytes k = port_->ask(command::calibration(false));
            const auto cal = parse_k(k, false);
            std::string l = "  sensor " + std::to_string(s) + ": W " +
                            (answers(identify, w) ? hex(w) : "no reply");
            if (cal) {
                l += ", K 0g/1g " + fixed(cal->zero_g[0], 0) + "/" + fixed(cal->one_g[0], 0) + " " +
                     fixed(cal->zero_g[1], 0) + "/" + fixed(cal->one_g[1], 0) + " " +
                     fixed(cal->zero_g[2], 0) + "/" + fixed(cal->one_g[2], 0) +
                     (cal->plausible() ? "" : " (implausible)");
            } else {
                // zstard falls back to its default calibration; the Still step measures with
                // that one, as zstard will.
                l +=
                    ", K rejected (" + (k.empty() ? std::string("no reply") : hex(k)) +
                    "): zstard uses " +
                    std::to_string(driver::default_calibration(driver::ReceiverConfig{}).one_g[0]) +
                    " counts per g instead";
            }
            if (!k8_) {
                k8_ = cal ? *cal : to_probe(driver::default_calibration(driver::ReceiverConfig{}));
                k_sensor_ = s;
            }
            log_.line(l);
        }
        if (port_->gone()) {
            return lost();
        }
        // 16-bit mode
        const driver::Command mode16 = select_mode(true);
        const Bytes r16 = port_->ask(mode16);
        if (answers(mode16, r16)) {
            log_.line(std::string("  r -> ") + static_cast<char>(r16[0]) +
                      " (16-bit mode; receiver.r_replies = zZ accepts it)");
            static_cast<void>(port_->ask(
                command::focus(static_cast<std::uint8_t>(k_sensor_), dialect_.encoding())));
            k16_ = parse_k(port_->ask(command::calibration(true)), true);
            static_cast<void>(port_->ask(mode8));
        } else {
            log_.line("  r: " + (r16.empty() ? std::string("no reply") : hex(r16)) +
                      ": no 16-bit mode (keep receiver.mode16 = false)");
            if (!r16.empty()) {
                static_cast<void>(port_->ask(mode8));
            }
        }
        if (port_->gone()) {
            return lost();
        }
        if (port_->late_replies() > 0) {
            log_.line("  " + std::to_string(port_->late_replies()) +
                      " replies came after the driver's " + std::to_string(kReplyTimeout.count()) +
                      " ms time-out: zstard would count them as time-outs (a loaded host or a "
                      "slow receiver; raise receiver.reply_timeout_ms if it lasts)");
        }
        log_.verdict(true,
                     "answers: index " + std::string(dialect_.ascii_index ? "ASCII" : "raw") +
                         ", mask " + (dialect_.mask_msb_first ? "MSB" : "LSB") +
                         " first, sensors " + sensors_text(mask_) + (k16_ ? ", 16-bit mode" : ""));
        return kProbeOk;
    }

    int stream() {
        log_.step("3/6 Stream");
        const auto duration = milliseconds(static_cast<long>(o_.stream_seconds * 1000));
        const std::vector<ProbeFrame> frames =
            burst(*port_, mask_, dialect_.mask_msb_first, duration);
        if (port_->gone()) {
            return lost();
        }
        const StreamStats st = analyse_stream(frames);
        if (st.frames == 0) {
            log_.verdict(false,
                         "X was sent but no burst frame came in " + fixed(o_.stream_seconds, 1) +
                             " s: are the sensors on? (zstard would fall back to polling)");
            return kProbeNoAnswer;
        }
        std::string spf;
        for (unsigned v : st.samples_per_frame) {
            spf += (spf.empty() ? "" : "/") + std::to_string(v);
        }
        log_.line("  " + std::to_string(st.frames) + " frames, " + fixed(st.frame_rate_hz, 1) +
                  " per second and sensor by the stick's timestamps (30 expected), " +
                  fixed(st.host_rate_hz, 1) + " as they arrived, " + spf + " samples per frame");
        log_.line("  timestamp step " + fixed(st.step_mean_us, 0) +
                  " us (33333 expected), jitter " + fixed(st.step_jitter_us, 0) + " us, " +
                  std::to_string(st.lost_frames) + " frames lost");
        if (st.manage_mismatches > 0) {
            findings_.strict_manage_byte = false;
            findings_.manage_why = std::to_string(st.manage_mismatches) + " of " +
                                   std::to_string(st.frames) +
                                   " frames had a manage byte contradicting their length";
            log_.line("  manage byte: " + findings_.manage_why + " -> strict_manage_byte = false");
        } else {
            log_.line("  manage byte agrees with every frame's layout");
        }
        status_ignore_ = st.status_always_set;
        if (k16_) {
            static_cast<void>(port_->ask(select_mode(true)));
            const std::vector<ProbeFrame> f16 =
                burst(*port_, mask_, dialect_.mask_msb_first, milliseconds(1000));
            static_cast<void>(port_->ask(select_mode(false)));
            if (port_->gone()) {
                return lost();
            }
            const ByteOrderVerdict v = judge_sample_order(f16, *k16_);
            log_.line("  16-bit samples at rest: |a| = " + fixed(v.msb_first_g, 3) +
                      " g read MSB first, " + fixed(v.lsb_first_g, 3) + " g LSB first (" +
                      std::to_string(f16.size()) + " frames)");
            if (!f16.empty()) {
                findings_.sample_msb_first = v.msb_first();
                if (!v.msb_first()) {
                    findings_.sample_why = "16-bit samples at rest: " + fixed(v.lsb_first_g, 3) +
                                           " g read LSB first, " + fixed(v.msb_first_g, 3) +
                                           " g MSB first (matters with mode16 = true)";
                }
            }
        }
        const bool ok = plausible_rate(st);
        const std::string rate = "frame rate " + fixed(st.frame_rate_hz, 1) +
                                 "/s per sensor by the timestamps, " + fixed(st.host_rate_hz, 1) +
                                 "/s as read";
        log_.verdict(ok,
                     ok ? "streams at " + fixed(st.frame_rate_hz, 1) + " frames/s per sensor"
                        : rate + ": not a stick streaming at 30/s");
        if (!ok) {
            check_failed("Stream: " + rate + ", not 30/s on both clocks");
        }
        return kProbeOk;
    }

    int buttons() {
        log_.step("4/6 Buttons");
        const double timeout_s = o_.button_timeout_s.value_or(o_.yes ? 0.0 : 15.0);
        if (timeout_s <= 0) {
            log_.skipped("nobody to press them (--yes); button_bits stay " +
                         std::to_string(findings_.button_bits[0]) + " " +
                         std::to_string(findings_.button_bits[1]) + " " +
                         std::to_string(findings_.button_bits[2]));
            return kProbeOk;
        }
        static_cast<void>(
            port_->send(driver::command::start_burst(mask_, dialect_.mask_msb_first)));
        driver::FramerConfig fc;
        fc.strict_manage_byte = false;
        driver::Framer framer(fc);
        ButtonBitFinder finder(status_ignore_);
        Keyboard keyboard(o_.input_fd);
        std::array<std::optional<unsigned>, 3> found{};
        for (std::size_t b = 0; b < 3 && !port_->gone(); ++b) {
            log_.line("  press and release button " + std::to_string(b + 1) + " (" +
                      fixed(timeout_s, 0) + " s; Enter skips)");
            if (o_.on_button_prompt) {
                o_.on_button_prompt(static_cast<int>(b + 1));
            }
            const Clock::time_point deadline =
                Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                   std::chrono::duration<double>(timeout_s));
            while (!found.at(b) && !port_->gone() && Clock::now() < deadline &&
                   !keyboard.line_entered()) {
                const Bytes got = port_->read(0, milliseconds(50));
                framer.feed(std::span<const std::uint8_t>(got));
                while (auto f = framer.next()) {
                    const auto* bf = std::get_if<driver::BurstFrame>(&*f);
                    if (bf != nullptr && !found.at(b)) {
                        found.at(b) = finder.feed(bf->frame_status);
                    }
                }
            }
            if (found.at(b)) {
                finder.next(*found.at(b));
                log_.line("  button " + std::to_string(b + 1) + " -> status bit " +
                          std::to_string(*found.at(b)));
            } else {
                log_.line("  button " + std::to_string(b + 1) +
                          ": no status bit changed (skipped)");
            }
        }
        static_cast<void>(port_->write(driver::command::stop_burst().wire()));
        port_->drain();
        if (port_->gone()) {
            return lost();
        }
        // Buttons not found keep a default bit that no found button took.
        std::array<std::uint8_t, 3> bits{0, 1, 2};
        std::vector<unsigned> free_bits;
        for (unsigned bit = 0; bit < 8; ++bit) {
            if (std::none_of(
                    found.begin(), found.end(), [bit](const auto& v) { return v && *v == bit; })) {
                free_bits.push_back(bit);
            }
        }
        std::string measured;
        for (std::size_t b = 0; b < 3; ++b) {
            if (found.at(b)) {
                bits.at(b) = static_cast<std::uint8_t>(*found.at(b));
                measured +=
                    (measured.empty() ? "" : ", ") + ("button " + std::to_string(b + 1) +
                                                      " set bit " + std::to_string(*found.at(b)));
            } else {
                bits.at(b) = static_cast<std::uint8_t>(free_bits.front());
                free_bits.erase(free_bits.begin());
            }
        }
        findings_.button_bits = bits;
        findings_.buttons_why =
            "pressed in turn: " + (measured.empty() ? std::string("none seen") : measured);
        const bool all =
            std::all_of(found.begin(), found.end(), [](const auto& v) { return v.has_value(); });
        log_.verdict(all,
                     "button_bits = " + std::to_string(bits[0]) + " " + std::to_string(bits[1]) +
                         " " + std::to_string(bits[2]) +
                         (all ? "" : " (some buttons were not seen)"));
        return kProbeOk;
    }

    int still() {
        log_.step("5/6 Still");
        if (!k8_) {
            log_.skipped("no K calibration to measure against");
            return kProbeOk;
        }
        if (!o_.yes) {
            // A moment to lay the pen down after reading the line: its first second would be
            // motion.
            log_.line("  lay the pen down and hold it still: measuring " +
                      fixed(o_.still_seconds, 0) + " s, starting in 2 s ...");
            static_cast<void>(port_->read(0, milliseconds(2000)));
        }
        const auto frames = burst(*port_,
                                  mask_,
                                  dialect_.mask_msb_first,
                                  milliseconds(static_cast<long>(o_.still_seconds * 1000)));
        if (port_->gone()) {
            return lost();
        }
        const StillStats st = analyse_still(frames, k_sensor_, *k8_);
        if (st.samples == 0) {
            log_.verdict(false, "no samples of sensor " + std::to_string(k_sensor_));
            return kProbeNoAnswer;
        }
        log_.line("  sensor " + std::to_string(k_sensor_) + ", " + std::to_string(st.samples) +
                  " samples: noise x/y/z " + fixed(st.sd_counts[0], 2) + "/" +
                  fixed(st.sd_counts[1], 2) + "/" + fixed(st.sd_counts[2], 2) +
                  " counts = " + fixed(st.sd_ms2[0], 3) + "/" + fixed(st.sd_ms2[1], 3) + "/" +
                  fixed(st.sd_ms2[2], 3) + " m/s^2");
        const double error = std::abs(st.mean_g - 1.0);
        log_.line("  |a| at rest " + fixed(st.mean_g, 3) + " g (1 g expected, off by " +
                  fixed(error * 100, 1) + " %)");
        findings_.notes.push_back("at rest |a| = " + fixed(st.mean_g, 3) +
                                  " g with the stick's K; noise " + fixed(st.sd_ms2[0], 3) + "/" +
                                  fixed(st.sd_ms2[1], 3) + "/" + fixed(st.sd_ms2[2], 3) + " m/s^2");
        const bool moving = std::max({st.sd_counts[0], st.sd_counts[1], st.sd_counts[2]}) > 3.0;
        if (moving) {
            log_.verdict(
                false, "the pen moved (noise above 3 counts): lay it down and run the probe again");
            check_failed("Still: the pen moved; lay it down and run the probe again");
        } else if (error > 0.05 || !k8_->plausible()) {
            log_.verdict(false,
                         "the K calibration is off by more than 5 %: run `zstarctl calibrate` "
                         "once zstard runs");
            check_failed("Still: |a| at rest is " + fixed(st.mean_g, 3) +
                         " g; run `zstarctl calibrate` once zstard runs");
        } else {
            log_.verdict(true, "at rest within 5 % of 1 g: the K calibration is plausible");
        }
        return kProbeOk;
    }

    int write() {
        log_.step("6/6 Write");
        findings_.usb_product_id = pid_;
        if (pid_) {
            findings_.pid_why = "the receiver enumerates as 15a2:" + hex4(*pid_);
        }
        if (o_.device != "auto") {
            findings_.device = o_.device;
            findings_.device_why = "the receiver answered on this path (--device)";
        } else if (!auto_device_.empty()) {
            findings_.device = auto_device_;
            findings_.device_why =
                "not a Freescale device: zstard's `auto` would not find it, so it is named";
        }
        findings_.notes.insert(findings_.notes.begin(), "probed " + path_);
        const std::string text = probe_config_text(findings_);
        if (io_.stop_requested()) {
            return interrupted();  // stopped during the step before: nothing is written
        }
        if (o_.out.empty()) {
            log_.line("  configuration (stdout; --out FILE writes it):");
            io_.out << '\n' << text << std::flush;
        } else {
            std::ofstream out(o_.out, std::ios::trunc);
            out << text;
            out.close();
            if (!out) {
                log_.verdict(false, "cannot write " + o_.out);
                return kProbeFailed;
            }
            log_.line("  wrote " + o_.out);
            log_.line("  install: sudo install -m 644 " + o_.out +
                      " /etc/zstard/zstard.conf && "
                      "sudo systemctl restart zstard");
        }
        log_.config(text);  // the record shows what was written, wherever it went
        if (!failed_checks_.empty()) {
            // Written all the same (every key in it was measured), but the receiver does not
            // work as it should: no exit 0.
            for (const std::string& what : failed_checks_) {
                log_.verdict(false, "the configuration is written, but " + what);
            }
            return kProbeCheckFailed;
        }
        log_.verdict(true, "the receiver works with this configuration");
        return kProbeOk;
    }

    const ProbeOptions& o_;
    Io& io_;
    Log log_;
    boost::asio::io_context io_context_;
    std::unique_ptr<Port> port_;
    std::string path_;
    std::string auto_device_;  ///< what the config must name when `auto` would not find path_
    std::optional<std::uint16_t> pid_;
    Dialect dialect_;
    std::uint16_t mask_ = 0;
    std::optional<ProbeCalibration> k8_;
    std::optional<ProbeCalibration> k16_;
    unsigned k_sensor_ = 0;
    std::uint8_t status_ignore_ = 0;
    ProbeFindings findings_;
    std::vector<std::string> failed_checks_;  ///< steps that failed without stopping the probe
};

}  // namespace

int run_probe(const ProbeOptions& options, Io& io) {
    return Probe(options, io).run();
}

}  // namespace zstar::ctl
