// libFuzzer target: the whole receive chain as the daemon runs it, without its sockets. A fake
// stick (fake::StickEmulator, answering what the protocol writes, with simulated strokes) and the
// fuzzer's own hostile bytes, interleaved with time steps, go into ReceiverProtocol; its samples
// and gaps go through the daemon's adapters into the Pipeline; every event becomes the line a
// client would read, which the client half of proto must decode again.
//
// Input layout (see README.md): byte 0 the configuration, byte 1 the simulator's seed, then one
// operation per op byte (some with argument bytes).
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "zstar/core/pipeline.hpp"
#include "zstar/driver/protocol.hpp"
#include "zstar/fake/sources.hpp"
#include "zstar/fake/stick_emulator.hpp"
#include "zstar/proto/codec.hpp"
#include "zstar/sim/stroke_simulator.hpp"

#include "adapters.hpp"
#include "fuzz_check.hpp"

namespace zstar {
namespace {

using fuzz::check;
using Clock = driver::Clock;

bool finite3(const std::array<double, 3>& v) {
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

/// What a client would read: each event encoded, checked, and decoded again.
class LineChecker final : public core::EventSink {
public:
    void on_event(const core::Event& event) override {
        const std::optional<proto::Message> message = daemon::to_message(event);
        if (const auto* s = std::get_if<proto::Stroke>(&*message)) {
            // A result must be a number a navigation system can use, whatever the input was.
            check(std::isfinite(s->distance) && s->distance >= 0, "STROKE distance not finite");
            check(finite3(s->displacement), "STROKE displacement not finite");
            check(std::isfinite(s->confidence) && s->confidence >= 0 && s->confidence <= 1,
                  "STROKE confidence outside [0, 1]");
            check(s->t_start <= s->t_end, "STROKE ends before it starts");
            if (s->path) {
                for (const auto& p : *s->path) {
                    check(std::isfinite(p.t) && finite3(p.p), "STROKE path not finite");
                }
            }
        } else if (const auto* p = std::get_if<proto::Position>(&*message)) {
            check(finite3(p->position), "POSITION not finite");
        } else if (const auto* sample = std::get_if<proto::Sample>(&*message)) {
            check(finite3(sample->acc), "SAMPLE acceleration not finite");
        }
        const std::string line = proto::encode(*message);
        check(!line.empty() && line.back() == '\n', "a line without its newline");
        check(line.find('\n') == line.size() - 1, "a newline inside a line");
        const proto::Decoded decoded = proto::decode(line);
        const auto* back = std::get_if<proto::Message>(&decoded);
        check(back != nullptr, "a daemon line that the client decoder does not take");
        check(back->index() == message->index(), "a line decoded as another class");
        ++lines_;
    }

private:
    std::uint64_t lines_ = 0;
};

class LinkListener final : public driver::ProtocolListener {
public:
    void on_state(driver::LinkState state, std::string_view reason) override {
        static_cast<void>(state);
        static_cast<void>(reason);
    }
    void on_sensor(const driver::SensorInfo& info) override {
        check(info.index < kMaxSensors, "sensor index out of range");
    }
};

/// Reads the operation script; past its end every read gives 0.
class Script {
public:
    explicit Script(std::span<const std::uint8_t> bytes)
        : bytes_(bytes) {}
    [[nodiscard]] bool done() const noexcept { return at_ >= bytes_.size(); }
    std::uint8_t next() noexcept { return at_ < bytes_.size() ? bytes_[at_++] : 0; }
    std::span<const std::uint8_t> take(std::size_t n) noexcept {
        n = std::min(n, bytes_.size() - std::min(at_, bytes_.size()));
        const auto out = bytes_.subspan(at_, n);
        at_ += n;
        return out;
    }

private:
    std::span<const std::uint8_t> bytes_;
    std::size_t at_ = 0;
};

struct Chain {
    driver::ReceiverConfig config;
    LinkListener link;
    LineChecker lines;
    core::Pipeline pipeline;
    daemon::PipelineFeeder feeder;
    driver::ReceiverProtocol protocol;
    fake::StickEmulator stick;
    Clock::time_point now{std::chrono::seconds(1000)};

    Chain(const driver::ReceiverConfig& receiver,
          const core::PipelineConfig& pipeline_config,
          fake::StickConfig stick_config,
          fake::SampleSource source)
        : config(receiver)
        , pipeline(pipeline_config)
        , feeder(pipeline, lines)
        , protocol(config, link, feeder)
        , stick(std::move(stick_config), std::move(source)) {
        reopen();
    }

    /// What the Receiver does when the protocol gives up or the port is reopened: the same
    /// session starts again (a new epoch for the decoder and the pipeline).
    void reopen() {
        protocol.start(now);
        exchange();
    }

    /// The protocol's writes go to the stick, and the stick's answers come back, until quiet.
    void exchange() {
        if (protocol.failed()) {
            protocol.start(now);  // the Receiver's reopen, without its back-off delay
        }
        for (int round = 0; round < 8; ++round) {
            static_cast<void>(protocol.take_input_flush());
            const std::vector<std::uint8_t> out = protocol.take_output();
            if (out.empty()) {
                break;
            }
            const std::vector<std::uint8_t> reply = stick.on_host_bytes(out);
            if (!reply.empty()) {
                device(reply);
            }
        }
    }

    void device(std::span<const std::uint8_t> bytes) { protocol.on_bytes(bytes, now); }

    void advance(std::chrono::milliseconds step) {
        now += step;
        if (const auto deadline = protocol.deadline(); deadline && *deadline <= now) {
            protocol.on_timer(now);
        }
        exchange();
    }

    /// One radio period of the stick, possibly damaged: `flip` xors one byte of it.
    void period(std::optional<std::pair<std::size_t, std::uint8_t>> flip) {
        auto bytes = stick.next_period();
        if (bytes && !bytes->empty()) {
            if (flip) {
                (*bytes)[flip->first % bytes->size()] ^= flip->second;
            }
            device(*bytes);
        }
        advance(std::chrono::milliseconds(33));
    }
};

}  // namespace
}  // namespace zstar

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace zstar;
    if (size < 2) {
        return 0;
    }
    const std::uint8_t mode = data[0];
    driver::ReceiverConfig receiver;
    receiver.mode16 = (mode & 0x01U) != 0;
    receiver.strict_manage_byte = (mode & 0x02U) == 0;
    core::PipelineConfig pipeline;
    pipeline.method = (mode & 0x04U) != 0 ? core::Method::Thesis : core::Method::Default;
    pipeline.emit_samples = true;
    pipeline.emit_positions = true;
    // Short windows, so that a few hundred op bytes make strokes and solve them.
    pipeline.max_stroke_s = 4;
    pipeline.history_samples = 2048;
    fake::StickConfig stick;
    stick.sensors = (mode & 0x08U) != 0 ? 3 : 1;
    stick.dialect.r_reply = (mode & 0x10U) != 0 ? 'Z' : 'z';
    sim::SimConfig sim;
    sim.seed = data[1];
    sim.preset = (mode & 0x20U) != 0 ? sim::Preset::Full : sim::Preset::Replica;

    Chain chain(receiver, pipeline, stick, fake::simulated_source(sim));
    Script script(std::span<const std::uint8_t>(data + 2, size - 2));
    // At most 900 sensor-frames per input (30 s of strokes at one sensor, 10 s at three), so
    // that one input stays well inside -timeout=1 under the sanitizers on a loaded machine (a
    // 30 s input at three sensors in 16-bit mode took 0.6-1.3 s there).
    unsigned periods_left = 900 / stick.sensors;
    while (!script.done() && periods_left > 0) {
        const std::uint8_t op = script.next();
        const unsigned arg = op >> 3U;
        switch (op & 7U) {
            case 0:
            case 1:  // (arg + 1) clean radio periods
                for (unsigned i = 0; i <= arg && periods_left > 0; ++i, --periods_left) {
                    chain.period(std::nullopt);
                }
                break;
            case 2: {  // a damaged period: one byte xor-ed
                const std::size_t at = script.next();
                const auto mask = static_cast<std::uint8_t>(script.next() | 1U);
                chain.period(std::make_pair(at, mask));
                --periods_left;
                break;
            }
            case 3:  // hostile bytes straight from the script
                chain.device(script.take(arg * 4U + 1U));
                chain.exchange();
                break;
            case 4:  // time passes with nothing from the stick: time-outs, stale, retries
                chain.advance(std::chrono::milliseconds(static_cast<long>(arg) * 250 + 1));
                break;
            case 5:  // lost radio periods
                chain.stick.skip_periods(arg + 1U);
                break;
            case 6:  // the stick resets (power cycle) while the host goes on
                chain.stick.reset();
                chain.advance(std::chrono::milliseconds(1));
                break;
            default:  // the host end is reopened (an unplug and replug)
                chain.pipeline.flush(chain.lines);
                chain.reopen();
                break;
        }
    }
    chain.pipeline.flush(chain.lines);
    return 0;
}
