// The ZSTAR3 stick's command interpreter and burst-frame generator (docs/receiver-protocol.md
// §3, §5, §10).
#include "zstar/fake/stick_emulator.hpp"

#include <algorithm>
#include <stdexcept>
#include <utility>

namespace zstar::fake {

namespace {

constexpr std::uint8_t kOk = 0x00;
constexpr std::uint8_t kError = 0x01;
constexpr std::size_t kMaxRegisterWrite = 6;  // J len 1..6
constexpr std::size_t kMaxRegisterRead = 8;   // j len 1..8

void append_hex(std::vector<std::uint8_t>& out, std::uint32_t value, int digits) {
    static constexpr char kDigits[] = "0123456789ABCDEF";
    for (int shift = (digits - 1) * 4; shift >= 0; shift -= 4) {
        out.push_back(static_cast<std::uint8_t>(kDigits[(value >> shift) & 0xFU]));
    }
}

/// Counts are 8-bit readings; anything outside the signed byte range is clipped.
std::int16_t clip(std::int16_t count) noexcept {
    return std::clamp<std::int16_t>(count, -128, 127);
}

std::uint8_t as_byte(std::int16_t count) noexcept {
    return static_cast<std::uint8_t>(static_cast<std::uint16_t>(clip(count)) & 0xFFU);
}

/// 16-bit layout: the 8-bit reading in the high byte (1 g = 0x3F00).
std::uint16_t as_word(std::int16_t count) noexcept {
    return static_cast<std::uint16_t>(static_cast<std::uint16_t>(clip(count)) << 8U);
}

void append_word(std::vector<std::uint8_t>& out, std::uint16_t word) {
    out.push_back(static_cast<std::uint8_t>(word >> 8U));
    out.push_back(static_cast<std::uint8_t>(word & 0xFFU));
}

bool is_forbidden(std::uint8_t c) noexcept {
    return c == 'Z' || c == 'h' || c == 'Q' || c == 'k' || c == 'a' || (c >= '0' && c <= '9');
}

/// '0'-'9', 'A'-'F' (and 'a'-'f') as 0..15.
std::optional<std::uint8_t> ascii_index(std::uint8_t c) noexcept {
    if (c >= '0' && c <= '9') {
        return static_cast<std::uint8_t>(c - '0');
    }
    if (c >= 'A' && c <= 'F') {
        return static_cast<std::uint8_t>(c - 'A' + 10);
    }
    if (c >= 'a' && c <= 'f') {
        return static_cast<std::uint8_t>(c - 'a' + 10);
    }
    return std::nullopt;
}

std::uint8_t rate_code(unsigned samples_per_frame) noexcept {
    switch (samples_per_frame) {
        case 2:
            return 0b01;
        case 4:
            return 0b10;
        default:
            return 0b00;
    }
}

}  // namespace

std::vector<std::vector<std::uint8_t>> split_before_frames(std::span<const std::uint8_t> bytes) {
    std::vector<std::vector<std::uint8_t>> chunks;
    for (const std::uint8_t b : bytes) {
        if (chunks.empty() || (b == '[' && !chunks.back().empty())) {
            chunks.emplace_back();
        }
        chunks.back().push_back(b);
    }
    return chunks;
}

StickEmulator::StickEmulator(StickConfig config, SampleSource source)
    : config_(std::move(config))
    , source_(std::move(source)) {
    if (config_.sensors < 1 || config_.sensors > kMaxSensors) {
        throw std::invalid_argument("StickConfig.sensors must be 1..16");
    }
    if (config_.samples_per_frame != 1 && config_.samples_per_frame != 2 &&
        config_.samples_per_frame != 4) {
        throw std::invalid_argument("StickConfig.samples_per_frame must be 1, 2 or 4");
    }
    for (const std::uint8_t bit : config_.dialect.button_bits) {
        if (bit > 7) {
            throw std::invalid_argument("Dialect.button_bits must be bit numbers 0..7");
        }
    }
    reset();
}

void StickEmulator::reset() {
    pending_.clear();
    bursting_ = false;
    mode16_ = false;
    burst_mask_ = 0;
    focus_ = 0;
    ticks_ = config_.first_ticks & kTicksMask;
    period_phase_ = 0;
    samples_per_frame_ = config_.samples_per_frame;
    g_select_ = 0;
    registers_.fill(0);
    last_sample_.fill(std::nullopt);
    async_.clear();
}

std::uint16_t StickEmulator::connected_mask() const noexcept {
    return static_cast<std::uint16_t>((1U << config_.sensors) - 1U);
}

std::vector<std::uint8_t> StickEmulator::on_host_bytes(std::span<const std::uint8_t> bytes) {
    host_log_.insert(host_log_.end(), bytes.begin(), bytes.end());
    if (!answering()) {
        return {};  // without DTR the stick's firmware is not listening: the bytes are lost
    }
    pending_.insert(pending_.end(), bytes.begin(), bytes.end());
    std::vector<std::uint8_t> reply;
    std::size_t used = 0;
    for (;;) {
        const std::optional<std::size_t> length = command_length(used);
        if (!length || used + *length > pending_.size()) {
            break;
        }
        execute(std::span<const std::uint8_t>(pending_.data() + used, *length), reply);
        used += *length;
    }
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(used));
    return reply;
}

std::optional<std::size_t> StickEmulator::command_length(std::size_t at) const {
    if (at >= pending_.size()) {
        return std::nullopt;
    }
    switch (pending_[at]) {
        case 'N':
        case 'g':
        case 'M':
        case 'a':
        case '>':
        case 'Q':
            return 2;
        case 'X':
        case 'h':
        case 'j':
        case 'L':
            return 3;
        case 'P':
            return 6;
        case 'k':
            return mode16_ ? 13 : 7;
        case 'J': {
            if (pending_.size() < at + 3) {
                return std::nullopt;
            }
            const std::size_t len = pending_[at + 2];
            // An impossible length is not followed by data: only the header is consumed.
            return len <= kMaxRegisterWrite ? 3 + len : 3;
        }
        default:
            return 1;
    }
}

void StickEmulator::queue_async(std::uint8_t command, std::span<const std::uint8_t> data) {
    std::vector<std::uint8_t> answer{'{', command};
    append_hex(answer, kOk, 2);
    append_hex(answer, focus_, 2);
    for (const std::uint8_t b : data) {
        append_hex(answer, b, 2);
    }
    answer.push_back('}');
    async_.push_back(std::move(answer));
}

SensorSample StickEmulator::poll_sample(unsigned sensor) {
    if (sensor >= config_.sensors) {
        return {};
    }
    if (!bursting_ && !replay_ && !exhausted_ && source_) {
        if (std::optional<SensorSample> fresh = source_(sensor)) {
            last_sample_.at(sensor) = *fresh;
        } else {
            exhausted_ = true;
        }
    }
    return last_sample_.at(sensor).value_or(SensorSample{});
}

std::uint8_t StickEmulator::status_byte(std::uint8_t buttons) const noexcept {
    unsigned ss = 0;
    for (std::size_t i = 0; i < config_.dialect.button_bits.size(); ++i) {
        if (((static_cast<unsigned>(buttons) >> i) & 1U) != 0U) {
            ss |= 1U << config_.dialect.button_bits[i];
        }
    }
    return static_cast<std::uint8_t>(ss);
}

void StickEmulator::execute(std::span<const std::uint8_t> cmd, std::vector<std::uint8_t>& reply) {
    const std::uint8_t c = cmd[0];
    if (is_forbidden(c)) {
        ++forbidden_;  // ignored: in particular `Z` must never "jump to the bootloader"
        return;
    }
    auto put = [&reply](std::initializer_list<std::uint8_t> bytes) {
        reply.insert(reply.end(), bytes.begin(), bytes.end());
    };
    switch (c) {
        case 'R':
            mode16_ = false;
            put({'N'});
            break;
        case 'r':
            mode16_ = true;
            put({config_.dialect.r_reply});
            break;
        case 'C':
            put({'c'});
            break;
        case 'I':
            reply.insert(reply.end(), config_.info_text.begin(), config_.info_text.end());
            break;
        case 'n':
            put({focus_});
            append_mask(reply, connected_mask());
            break;
        case 'N': {
            const std::optional<std::uint8_t> index =
                config_.dialect.ascii_index ? ascii_index(cmd[1])
                                            : std::optional<std::uint8_t>(cmd[1] & 0x0FU);
            if (!index) {
                break;  // not an index in this stick's encoding: no reply, focus unchanged
            }
            focus_ = *index;
            put({'n', cmd[1]});
            break;
        }
        case 'W':
            reply.insert(reply.end(), config_.identity.begin(), config_.identity.end());
            break;
        case 'H':
            put({'h',
                 static_cast<std::uint8_t>(config_.netnum >> 8U),
                 static_cast<std::uint8_t>(config_.netnum & 0xFFU)});
            break;
        case 'O':
            put({'X', 0, 'Y', 0, 'Z', 0});
            break;
        case 'K': {
            const auto& k = config_.calibration;
            if (mode16_) {
                put({'X', k[0], 0, k[1], 0, 'Y', k[2], 0, k[3], 0, 'Z', k[4], 0, k[5], 0});
            } else {
                put({'X', k[0], k[1], 'Y', k[2], k[3], 'Z', k[4], k[5]});
            }
            break;
        }
        case 'G':
            put({g_select_});
            break;
        case 'g':
            g_select_ = cmd[1];
            put({'G', kOk});
            queue_async('g');
            break;
        case 'm':
            put({rate_code(samples_per_frame_)});
            break;
        case 'M':
            if (config_.rate_settable && cmd[1] <= 2) {
                samples_per_frame_ = 1U << cmd[1];
            }
            put({'m', kOk});
            queue_async('M');
            break;
        case 'S':
            reply.insert(reply.end(), config_.rssi.begin(), config_.rssi.end());
            break;
        case 'A':
            put({'a', config_.rf_channel});
            break;
        case 'B':
            put({'b', config_.stick_state});
            break;
        case 'V': {
            const SensorSample s = poll_sample(focus_);
            const char axis[3] = {'x', 'y', 'z'};
            for (std::size_t i = 0; i < 3; ++i) {
                reply.push_back(static_cast<std::uint8_t>(axis[i]));
                if (mode16_) {
                    append_sample_word(reply, as_word(s.counts[i]));
                } else {
                    reply.push_back(as_byte(s.counts[i]));
                }
            }
            break;
        }
        case 'v': {
            const SensorSample s = poll_sample(focus_);
            const char axis[3] = {'x', 'y', 'z'};
            for (std::size_t i = 0; i < 3; ++i) {
                reply.push_back(static_cast<std::uint8_t>(axis[i]));
                append_sample_word(reply, as_word(s.counts[i]));
            }
            put({'s', status_byte(s.buttons), 't', 0, 0, 'b', 0, 0});
            break;
        }
        case 'X': {
            burst_mask_ = config_.dialect.mask_lsb_first
                              ? static_cast<std::uint16_t>((cmd[2] << 8U) | cmd[1])
                              : static_cast<std::uint16_t>((cmd[1] << 8U) | cmd[2]);
            bursting_ = config_.bursts;
            put({'x'});
            append_mask(reply, connected_mask());
            break;
        }
        case 'x':
            bursting_ = false;
            put({'X'});
            break;
        case 'J': {
            if (cmd.size() == 3) {  // length out of range: refused, nothing relayed
                put({'j', kError});
                break;
            }
            const std::size_t addr = cmd[1];
            for (std::size_t i = 3; i < cmd.size(); ++i) {
                registers_.at((addr + i - 3) & 0xFFU) = cmd[i];
            }
            put({'j', kOk});
            queue_async('J');
            break;
        }
        case 'j': {
            std::size_t len = cmd[2];
            if (len > kMaxRegisterRead) {
                len &= 0x0FU;  // tolerate ASCII '1'..'8'
            }
            len = std::clamp<std::size_t>(len, 1, kMaxRegisterRead);
            std::vector<std::uint8_t> data;
            for (std::size_t i = 0; i < len; ++i) {
                data.push_back(registers_.at((cmd[1] + i) & 0xFFU));
            }
            put({'J', kOk});
            queue_async('j', data);
            break;
        }
        case 'L':
            put({'l', kOk});
            queue_async('L');
            break;
        case 'l':
            put({'L', kOk});
            queue_async('l');
            break;
        case 'P':
            put({'p', kOk});
            queue_async('P');
            break;
        case 'p':
            put({'P', kOk});
            queue_async('p');
            break;
        case '>':
            put({'<', kOk});
            queue_async('>');
            break;
        default:  // U (debug text), u, unknown bytes: no reply
            break;
    }
}

void StickEmulator::append_frame(unsigned sensor,
                                 std::span<const SensorSample> samples,
                                 std::vector<std::uint8_t>& out) const {
    out.push_back('[');
    append_hex(out, ticks_ & kTicksMask, 6);
    const unsigned mm = (static_cast<unsigned>(rate_code(samples_per_frame_)) << 6U) |
                        ((mode16_ ? 1U : 0U) << 5U) | (sensor & 0x0FU);
    append_hex(out, mm, 2);
    for (const SensorSample& s : samples) {
        for (const std::int16_t count : s.counts) {
            if (mode16_) {
                const std::uint16_t word = as_word(count);
                append_hex(out,
                           config_.dialect.sample_lsb_first
                               ? static_cast<std::uint16_t>((word >> 8U) | (word << 8U))
                               : word,
                           4);
            } else {
                append_hex(out, as_byte(count), 2);
            }
        }
        append_hex(out, 0x01, 2);  // per-sample data status
    }
    append_hex(out, status_byte(samples.back().buttons), 2);
    out.push_back(']');
}

void StickEmulator::append_mask(std::vector<std::uint8_t>& out, std::uint16_t mask) const {
    const auto high = static_cast<std::uint8_t>(mask >> 8U);
    const auto low = static_cast<std::uint8_t>(mask & 0xFFU);
    if (config_.dialect.mask_lsb_first) {
        out.insert(out.end(), {low, high});
    } else {
        out.insert(out.end(), {high, low});
    }
}

void StickEmulator::append_sample_word(std::vector<std::uint8_t>& out, std::uint16_t word) const {
    if (config_.dialect.sample_lsb_first) {
        word = static_cast<std::uint16_t>((word >> 8U) | (word << 8U));
    }
    append_word(out, word);
}

void StickEmulator::advance_ticks() noexcept {
    const std::uint32_t step = period_phase_ == 2 ? 8334 : 8333;
    period_phase_ = (period_phase_ + 1) % 3;
    ticks_ = (ticks_ + step) & kTicksMask;
}

void StickEmulator::skip_periods(std::uint64_t periods) noexcept {
    const std::uint64_t cycles = periods / 3;
    ticks_ = static_cast<std::uint32_t>(
        (ticks_ + (cycles % (kTicksMask + 1ULL)) * kTicksPerThreePeriods) & kTicksMask);
    for (std::uint64_t i = 0; i < periods % 3; ++i) {
        advance_ticks();
    }
}

void StickEmulator::set_burst_bytes(std::vector<std::uint8_t> bytes) {
    replay_ = true;
    exhausted_ = false;
    replay_chunks_.clear();
    for (std::vector<std::uint8_t>& chunk : split_before_frames(bytes)) {
        replay_chunks_.push_back(std::move(chunk));
    }
}

std::optional<std::vector<std::uint8_t>> StickEmulator::next_period() {
    std::vector<std::uint8_t> out;
    for (const std::vector<std::uint8_t>& answer : async_) {
        out.insert(out.end(), answer.begin(), answer.end());
    }
    async_.clear();
    auto done = [&out]() -> std::optional<std::vector<std::uint8_t>> {
        if (out.empty()) {
            return std::nullopt;
        }
        return std::move(out);
    };
    if (exhausted_) {
        return done();
    }
    if (!bursting_ || !answering()) {
        return out;
    }
    if (replay_) {
        if (replay_chunks_.empty()) {
            exhausted_ = true;
            return done();
        }
        const std::vector<std::uint8_t>& chunk = replay_chunks_.front();
        if (chunk.front() == '[') {
            ++frames_;
        }
        out.insert(out.end(), chunk.begin(), chunk.end());
        replay_chunks_.pop_front();
        advance_ticks();
        return out;
    }
    const std::uint16_t enabled = burst_mask_ & connected_mask();
    std::vector<std::uint8_t> frames;
    std::vector<SensorSample> samples(samples_per_frame_);
    std::uint64_t count = 0;
    for (unsigned sensor = 0; sensor < kMaxSensors; ++sensor) {
        if (((enabled >> sensor) & 1U) == 0) {
            continue;
        }
        for (SensorSample& s : samples) {
            std::optional<SensorSample> next = source_ ? source_(sensor) : std::nullopt;
            if (!next) {
                exhausted_ = true;  // an incomplete period is not sent
                return done();
            }
            s = *next;
        }
        last_sample_.at(sensor) = samples.back();
        append_frame(sensor, samples, frames);
        ++count;
    }
    frames_ += count;
    advance_ticks();
    out.insert(out.end(), frames.begin(), frames.end());
    return out;
}

}  // namespace zstar::fake
