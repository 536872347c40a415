// zstar-dump: run the ZSTAR3 driver on a device, on the built-in fake receiver, or over capture
// files, and print what it decodes (samples, gaps, link states, a summary).
#include <chrono>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "zstar/driver/asio.hpp"
#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/driver/receiver.hpp"
#include "zstar/driver/usb_locator.hpp"
#include "zstar/fake/pty_stick.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/version.hpp"

namespace {

using namespace zstar;

struct Options {
    std::string device;
    bool simulate = false;
    std::vector<std::string> files;
    std::string record;
    bool mode16 = false;
    unsigned every = 1;
    bool quiet = false;
    bool strict = false;
    double duration_s = 0;
    std::uint64_t seed = 1;
    std::string preset = "replica";
    unsigned sensors = 1;
    std::vector<std::uint16_t> pids{0x0120};
    std::string serial;
    std::string log_level = "warn";
};

/// Prints samples (every Nth) and every event; tracks the stroke button for a readable trace.
/// The link listener of a live receiver and the sample sink of both live and file decoding.
class Printer final : public driver::ReceiverListener, public driver::SampleSink {
public:
    Printer(unsigned every, bool quiet)
        : every_(every == 0 ? 1 : every)
        , quiet_(quiet) {}

    void on_state(driver::LinkState state, std::string_view reason) override {
        std::printf("# link %s (%.*s)\n",
                    std::string(driver::to_string(state)).c_str(),
                    static_cast<int>(reason.size()),
                    reason.data());
        std::fflush(stdout);
    }
    void on_connected(const std::string& path) override {
        std::printf("# opened %s\n", path.c_str());
    }
    void on_disconnected(const std::error_code& ec, std::string_view reason) override {
        std::printf("# disconnected: %.*s (%s)\n",
                    static_cast<int>(reason.size()),
                    reason.data(),
                    ec.message().c_str());
    }
    void on_sensor(const driver::SensorInfo& info) override {
        const auto& c = info.calibration;
        std::printf("# sensor %u: id %02X %02X %02X %02X %02X, K 0g [%d %d %d] 1g [%d %d %d]%s\n",
                    info.index,
                    info.identification[0],
                    info.identification[1],
                    info.identification[2],
                    info.identification[3],
                    info.identification[4],
                    c.zero_g[0],
                    c.zero_g[1],
                    c.zero_g[2],
                    c.one_g[0],
                    c.one_g[1],
                    c.one_g[2],
                    c.from_device ? "" : " (default)");
    }
    void on_sample(const driver::Sample& s) override {
        ++samples_;
        const double t = std::chrono::duration<double>(s.device_time).count();
        const bool pressed = (s.buttons & 1U) != 0;
        if (pressed != pressed_[s.sensor & 15U]) {
            pressed_[s.sensor & 15U] = pressed;
            std::printf(
                "# sensor %u button 1 %s at t=%.3f s\n", s.sensor, pressed ? "down" : "up", t);
        }
        if (quiet_ || s.seq % every_ != 0) {
            return;
        }
        std::printf(
            "S%-2u seq %7llu t %9.4f  counts %4d %4d %4d  g %+7.3f %+7.3f %+7.3f  buttons %u%u%u\n",
            s.sensor,
            static_cast<unsigned long long>(s.seq),
            t,
            s.counts[0],
            s.counts[1],
            s.counts[2],
            s.accel_g[0],
            s.accel_g[1],
            s.accel_g[2],
            s.buttons & 1U,
            (s.buttons >> 1U) & 1U,
            (s.buttons >> 2U) & 1U);
    }
    void on_gap(const driver::Gap& g) override {
        std::printf("# gap sensor %u: %u frames lost (%llu samples) between t=%.3f and t=%.3f s\n",
                    g.sensor,
                    g.lost_frames,
                    static_cast<unsigned long long>(g.lost_samples),
                    std::chrono::duration<double>(g.from).count(),
                    std::chrono::duration<double>(g.to).count());
    }
    [[nodiscard]] std::uint64_t samples() const noexcept { return samples_; }

private:
    unsigned every_;
    bool quiet_;
    std::uint64_t samples_ = 0;
    std::array<bool, 16> pressed_{};
};

void print_summary(const driver::FramerStats& f, const driver::DecoderStats& d) {
    std::printf(
        "# summary: %llu frames, %llu samples, %llu gaps (%llu frames / %llu samples lost), "
        "%llu bytes discarded, %llu invalid, %llu truncated frames\n",
        static_cast<unsigned long long>(d.frames),
        static_cast<unsigned long long>(d.samples),
        static_cast<unsigned long long>(d.gaps),
        static_cast<unsigned long long>(d.lost_frames),
        static_cast<unsigned long long>(d.lost_samples),
        static_cast<unsigned long long>(f.bytes_discarded),
        static_cast<unsigned long long>(f.invalid_frames),
        static_cast<unsigned long long>(f.truncated_frames));
}

int decode_files(const Options& opt) {
    int status = 0;
    for (const auto& path : opt.files) {
        driver::Capture capture;
        try {
            capture = driver::Capture::load(
                path, opt.strict ? driver::TailPolicy::Strict : driver::TailPolicy::Accept);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "zstar-dump: %s\n", e.what());
            status = 1;
            continue;
        }
        if (capture.truncated_tail) {
            // A recording cut by a crash or a full disk: use what is whole, say what is not.
            std::fprintf(
                stderr, "zstar-dump: warning: %s\n", capture.truncation_warning(path).c_str());
        }
        std::printf(
            "# file %s (%s)\n", path.c_str(), capture.raw ? "raw receiver bytes" : "capture");
        driver::ReceiverConfig config;
        config.mode16 = opt.mode16;
        driver::CaptureDecoder decoder(config);
        Printer printer(opt.every, opt.quiet);
        decoder.decode(capture, printer);
        print_summary(decoder.framer_stats(), decoder.decoder_stats());
    }
    return status;
}

int run_live(const Options& opt, const std::shared_ptr<spdlog::logger>& log) {
    boost::asio::io_context io;
    std::unique_ptr<fake::PtyStick> stick;
    std::unique_ptr<driver::DeviceLocator> locator;
    driver::UsbLocator* usb = nullptr;
    if (opt.simulate) {
        sim::SimConfig sim;
        sim.preset = opt.preset == "full" ? sim::Preset::Full : sim::Preset::Replica;
        sim.seed = opt.seed;
        fake::PtyStickOptions fo;
        fo.stick.sensors = opt.sensors;
        fo.pacing = fake::Pacing::RealTime;
        stick = std::make_unique<fake::PtyStick>(fo, fake::simulated_source(sim));
        stick->start();
        std::printf("# simulated receiver on %s (seed %llu, preset %s)\n",
                    stick->device_path().c_str(),
                    static_cast<unsigned long long>(opt.seed),
                    opt.preset.c_str());
        locator = std::make_unique<driver::PathLocator>(stick->device_path());
    } else if (opt.device == "auto") {
        driver::UsbMatch match;
        match.product_ids = opt.pids;
        match.serial = opt.serial;
        auto usb_locator = std::make_unique<driver::UsbLocator>(match);
        usb = usb_locator.get();
        locator = std::move(usb_locator);
    } else {
        locator = std::make_unique<driver::PathLocator>(opt.device);
    }

    driver::ReceiverOptions ro;
    ro.protocol.mode16 = opt.mode16;
    ro.record_path = opt.record;
    ro.record_metadata["tool"] = "zstar-dump";
    Printer printer(opt.every, opt.quiet);
    driver::Receiver receiver(io.get_executor(), std::move(locator), ro, printer, printer, log);
    if (usb != nullptr) {
        // Hot-plug only wakes the receiver up to rescan; the callback runs on libusb's thread.
        std::error_code ec;
        const bool hotplug = usb->enable_hotplug(
            [&io, &receiver] { boost::asio::post(io, [&receiver] { receiver.wake(); }); }, ec);
        if (!hotplug) {
            log->info("USB hot-plug unavailable ({}); rescanning on a timer",
                      ec ? ec.message() : "not supported");
        }
    }
    receiver.start();
    if (const auto rec = receiver.recording(); rec.active) {
        std::printf("# recording to %s\n", rec.path.c_str());
    }

    boost::asio::signal_set signals(io, SIGINT, SIGTERM);
    signals.async_wait([&](const boost::system::error_code& ec, int) {
        if (!ec) {
            receiver.stop();
            io.stop();
        }
    });
    boost::asio::steady_timer deadline(io);
    if (opt.duration_s > 0) {
        deadline.expires_after(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(opt.duration_s)));
        deadline.async_wait([&](const boost::system::error_code& ec) {
            if (!ec) {
                receiver.stop();
                io.stop();
            }
        });
    }
    io.run();
    print_summary(receiver.framer_stats(), receiver.protocol().decoder_stats());
    if (const auto rec = receiver.recording(); !rec.stopped_reason.empty()) {
        std::printf("# recording %s stopped: %s\n", rec.path.c_str(), rec.stopped_reason.c_str());
    }
    if (stick) {
        stick->stop();
    }
    return 0;
}

}  // namespace

// NOLINTNEXTLINE(bugprone-exception-escape): a set-up bug (CLI11 options) may terminate
int main(int argc, char** argv) {
    Options opt;
    CLI::App app{
        "zstar-dump: run the ZSTAR3 receiver driver and print the decoded samples.\n"
        "  zstar-dump --simulate                 built-in fake receiver with simulated strokes\n"
        "  zstar-dump --device /dev/zstar3       a real receiver (or --device auto: USB "
        "discovery)\n"
        "  zstar-dump FILE...                    decode captures or raw receiver byte files",
        "zstar-dump"};
    app.set_version_flag("--version", std::string("zstar-dump ") + zstar::kRelease);
    app.add_option(
        "files", opt.files, "Capture (.cap) or raw receiver byte files to decode offline");
    app.add_option(
        "-d,--device", opt.device, "Serial port of the receiver, or 'auto' for USB discovery");
    app.add_flag(
        "-s,--simulate", opt.simulate, "Run the built-in fake receiver on an internal pty");
    app.add_option(
        "--record",
        opt.record,
        "Tee the raw bytes of both directions into a capture file (never overwritten: if it "
        "exists, NAME.1.EXT, NAME.2.EXT ... is used)");
    app.add_flag("--mode16", opt.mode16, "Use the receiver's 16-bit mode (default 8-bit)");
    app.add_option("--every", opt.every, "Print every Nth sample (events are always printed)")
        ->check(CLI::PositiveNumber);
    app.add_flag("-q,--quiet", opt.quiet, "Print events and the summary only");
    app.add_flag("--strict",
                 opt.strict,
                 "FILE...: a capture whose last record is cut short is an error (default: warn "
                 "and decode the complete records before it)");
    app.add_option("--duration", opt.duration_s, "Stop after this many seconds (live modes)");
    app.add_option("--seed", opt.seed, "Simulator seed (--simulate)");
    app.add_option("--preset", opt.preset, "Simulated strokes: replica (3 cm, thesis-like) or full")
        ->check(CLI::IsMember({"replica", "full"}));
    app.add_option("--sensors", opt.sensors, "Simulated sensor boards (--simulate)")
        ->check(CLI::Range(1, 16));
    app.add_option("--pid", opt.pids, "USB product IDs accepted by --device auto (default 0x0120)");
    app.add_option("--serial", opt.serial, "Only the receiver with this USB serial number");
    app.add_option("--log-level", opt.log_level, "trace, debug, info, warn, error or off");
    CLI11_PARSE(app, argc, argv);

    const int modes =
        (opt.simulate ? 1 : 0) + (opt.device.empty() ? 0 : 1) + (opt.files.empty() ? 0 : 1);
    if (modes != 1) {
        std::fprintf(stderr,
                     "zstar-dump: give exactly one of --simulate, --device or FILE...\n%s",
                     app.help().c_str());
        return 2;
    }
    if (!opt.record.empty()) {
        // Past a file size limit the write must fail (the recording stops at a record
        // boundary), not kill the process.
        std::signal(SIGXFSZ, SIG_IGN);
    }
    auto log = spdlog::stderr_color_mt("driver");
    log->set_level(spdlog::level::from_str(opt.log_level));
    try {
        return opt.files.empty() ? run_live(opt, log) : decode_files(opt);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "zstar-dump: %s\n", e.what());
        return 1;
    }
}
