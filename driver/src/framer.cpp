// Sans-I/O frame parser for the ZSTAR3 receiver byte stream (contract in framer.hpp).
#include "zstar/driver/framer.hpp"

#include <algorithm>
#include <array>
#include <cstring>

namespace zstar::driver {
namespace {

constexpr std::uint8_t kBurstOpen = '[';
constexpr std::uint8_t kBurstClose = ']';
constexpr std::uint8_t kAsyncOpen = '{';
constexpr std::uint8_t kAsyncClose = '}';

/// Longest burst frame on the wire (16-bit, 4 samples), delimiters included.
constexpr std::size_t kMaxBurstBytes = 68;
/// Shortest async answer `{ cmd RR II }` and the most data bytes one may carry.
constexpr std::size_t kMinAsyncBytes = 7;
constexpr std::size_t kMaxAsyncData = 8;

/// Per-byte class used by every scan loop (one table lookup per byte keeps random input fast).
constexpr std::uint8_t kHexDigit = 0;    // 0-9, A-F: the burst frame alphabet
constexpr std::uint8_t kLowerHex = 1;    // a-f: scanned through, but makes the frame invalid
constexpr std::uint8_t kFrameStart = 2;  // '[' or '{'
constexpr std::uint8_t kOther = 3;

constexpr std::array<std::uint8_t, 256> make_hex_values() {
    std::array<std::uint8_t, 256> table{};
    for (unsigned c = 0; c < 256; ++c) {
        if (c >= '0' && c <= '9') {
            table[c] = static_cast<std::uint8_t>(c - '0');
        } else if (c >= 'A' && c <= 'F') {
            table[c] = static_cast<std::uint8_t>(c - 'A' + 10);
        } else {
            table[c] = 0xFF;
        }
    }
    return table;
}

constexpr std::array<std::uint8_t, 256> make_classes() {
    std::array<std::uint8_t, 256> table{};
    for (unsigned c = 0; c < 256; ++c) {
        if ((c >= '0' && c <= '9') || (c >= 'A' && c <= 'F')) {
            table[c] = kHexDigit;
        } else if (c >= 'a' && c <= 'f') {
            table[c] = kLowerHex;
        } else if (c == kBurstOpen || c == kAsyncOpen) {
            table[c] = kFrameStart;
        } else {
            table[c] = kOther;
        }
    }
    return table;
}

constexpr auto kHexValues = make_hex_values();
constexpr auto kClasses = make_classes();

/// Reads `digits` upper-case hex digits, most significant first. The caller has validated them.
std::uint32_t read_hex(const std::uint8_t* p, std::size_t digits) noexcept {
    std::uint32_t value = 0;
    for (std::size_t i = 0; i < digits; ++i) {
        value = (value << 4U) | kHexValues[p[i]];
    }
    return value;
}

std::uint8_t read_hex8(const std::uint8_t* p) noexcept {
    return static_cast<std::uint8_t>(read_hex(p, 2));
}

bool all_upper_hex(const std::uint8_t* p, std::size_t count) noexcept {
    for (std::size_t i = 0; i < count; ++i) {
        if (kClasses[p[i]] != kHexDigit) {
            return false;
        }
    }
    return true;
}

/// Bytes a text reply may contain: printable ASCII, CR, LF and TAB.
bool is_text_byte(std::uint8_t c) noexcept {
    return (c >= 0x20 && c <= 0x7E) || c == '\r' || c == '\n' || c == '\t';
}

struct BurstLayout {
    bool mode16 = false;
    std::uint8_t samples = 0;
};

/// The layout a burst frame of `length` bytes (delimiters included) must have, if any:
/// 12 + 8 n bytes in 8-bit mode and 12 + 14 n bytes in 16-bit mode, n = 1, 2 or 4.
std::optional<BurstLayout> layout_for_length(std::size_t length) noexcept {
    switch (length) {
        case 20:
            return BurstLayout{false, 1};
        case 28:
            return BurstLayout{false, 2};
        case 44:
            return BurstLayout{false, 4};
        case 26:
            return BurstLayout{true, 1};
        case 40:
            return BurstLayout{true, 2};
        case 68:
            return BurstLayout{true, 4};
        default:
            return std::nullopt;
    }
}

bool manage_matches(std::uint8_t manage, const BurstLayout& layout) noexcept {
    return manage_byte_matches(manage, layout.mode16, layout.samples);
}

/// Decodes a burst frame whose length and alphabet have been checked.
BurstFrame decode_burst(const std::uint8_t* p, const BurstLayout& layout, bool msb_first) noexcept {
    BurstFrame frame;
    frame.ticks = read_hex(p + 1, 6);
    frame.manage = read_hex8(p + 7);
    frame.sensor = static_cast<std::uint8_t>(frame.manage & 0x0FU);
    frame.mode16 = layout.mode16;
    frame.sample_count = layout.samples;
    std::size_t pos = 9;
    for (std::size_t s = 0; s < layout.samples; ++s) {
        BurstSample& sample = frame.samples[s];
        for (auto& count : sample.counts) {
            if (layout.mode16) {
                auto word = static_cast<std::uint16_t>(read_hex(p + pos, 4));
                if (!msb_first) {
                    word = static_cast<std::uint16_t>((word >> 8U) | (word << 8U));
                }
                count = static_cast<std::int16_t>(word);
                pos += 4;
            } else {
                count = static_cast<std::int8_t>(read_hex8(p + pos));
                pos += 2;
            }
        }
        sample.data_status = read_hex8(p + pos);
        pos += 2;
    }
    frame.frame_status = read_hex8(p + pos);
    return frame;
}

/// Decodes a closed `{...}` of `length` bytes; `parsed` tells whether it had the inferred layout
/// `{ cmd RR II [DD x n] }` (cmd printable, the rest upper-case hex, n <= 8).
AsyncAnswer decode_async(const std::uint8_t* p, std::size_t length) noexcept {
    AsyncAnswer answer;
    if (length >= 3) {
        answer.command = static_cast<char>(p[1]);
    }
    if (length < kMinAsyncBytes || (length - kMinAsyncBytes) % 2 != 0) {
        return answer;
    }
    const std::size_t data_size = (length - kMinAsyncBytes) / 2;
    const bool command_ok = p[1] > 0x20 && p[1] < 0x7F;
    if (data_size > kMaxAsyncData || !command_ok || !all_upper_hex(p + 2, length - 3)) {
        return answer;
    }
    answer.parsed = true;
    answer.result = read_hex8(p + 2);
    answer.sensor = read_hex8(p + 4);
    answer.data_size = static_cast<std::uint8_t>(data_size);
    for (std::size_t i = 0; i < data_size; ++i) {
        answer.data[i] = read_hex8(p + 6 + 2 * i);
    }
    return answer;
}

}  // namespace

bool manage_byte_matches(std::uint8_t manage, bool mode16, unsigned samples) noexcept {
    static constexpr std::array<std::uint8_t, 4> kSamplesForRate{1, 2, 4, 0};
    return ((manage & 0x20U) != 0) == mode16 && kSamplesForRate[manage >> 6U] == samples;
}

Framer::Framer(FramerConfig config)
    : config_(config) {
    // A cap below the longest burst frame would make such frames impossible to complete.
    config_.max_buffered_bytes = std::max(config_.max_buffered_bytes, kMaxBurstBytes);
}

void Framer::feed(std::span<const std::byte> bytes) {
    // std::byte and std::uint8_t may alias each other; this is a view, not a copy.
    feed(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(bytes.data()),
                                       bytes.size()));
}

void Framer::feed(std::span<const std::uint8_t> bytes) {
    stats_.bytes_in += bytes.size();
    const std::size_t cap = config_.max_buffered_bytes;
    if (bytes.size() >= cap) {
        // Only the newest `cap` bytes survive: drop what is buffered and the head of the input
        // without copying either.
        discard(buffered());
        const std::size_t dropped = bytes.size() - cap;
        if (dropped > 0) {
            stats_.bytes_discarded += dropped;
            if (!skipping_) {
                skipping_ = true;
                ++stats_.resyncs;
            }
        }
        buffer_.assign(bytes.end() - static_cast<std::ptrdiff_t>(cap), bytes.end());
        head_ = 0;
        return;
    }
    if (buffered() + bytes.size() > cap) {
        discard(buffered() + bytes.size() - cap);
    }
    // Compact once the consumed prefix is at least half the buffer: amortised O(1) per byte and
    // the vector never grows past twice the cap.
    if (head_ > 0 && head_ * 2 >= buffer_.size()) {
        buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(head_));
        head_ = 0;
    }
    buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

void Framer::expect_reply(const ReplySpec& spec) noexcept {
    if (expected_ && expected_->text && text_len_ > 0) {
        flush_text_ = true;
    }
    expected_ = spec;
}

void Framer::cancel_reply() noexcept {
    if (expected_ && expected_->text && text_len_ > 0) {
        flush_text_ = true;
    }
    expected_.reset();
}

void Framer::reset() noexcept {
    stats_.bytes_discarded += buffered();
    buffer_.clear();
    head_ = 0;
    expected_.reset();
    scan_ = 0;
    scan_lower_ = false;
    text_len_ = 0;
    flush_text_ = false;
    skipping_ = false;
}

void Framer::advance(std::size_t count) noexcept {
    head_ += count;
    scan_ = 0;
    scan_lower_ = false;
    text_len_ = 0;
    if (head_ == buffer_.size()) {
        buffer_.clear();  // keeps the capacity: no allocation on the next feed
        head_ = 0;
    }
}

void Framer::discard(std::size_t count) noexcept {
    if (count == 0) {
        return;
    }
    stats_.bytes_discarded += count;
    if (!skipping_) {
        skipping_ = true;
        ++stats_.resyncs;
    }
    advance(count);
}

void Framer::truncate(std::size_t count) noexcept {
    ++stats_.truncated_frames;
    discard(count);
}

void Framer::emit_text(std::optional<Frame>& out) {
    const auto* p = buffer_.data() + head_;
    out.emplace(TextReply{std::string(reinterpret_cast<const char*>(p), text_len_)});
    ++stats_.texts;
    skipping_ = false;
    advance(text_len_);
}

std::optional<Frame> Framer::next() noexcept {
    std::optional<Frame> out;
    if (flush_text_) {
        flush_text_ = false;
        if (text_len_ > 0) {
            emit_text(out);
            return out;
        }
    }
    // Zero-length expectations complete without input.
    if (expected_ && expected_->length == 0) {
        if (expected_->text) {
            out.emplace(TextReply{});
            ++stats_.texts;
        } else {
            out.emplace(Reply{});
            ++stats_.replies;
        }
        expected_.reset();
        return out;
    }
    // Every pass either returns or consumes at least one byte, so the loop is bounded by input.
    while (head_ < buffer_.size()) {
        Step step = Step::Consumed;
        if (!expected_) {
            step = parse_frame(out);
        } else if (expected_->text) {
            step = step_text(out);
        } else {
            step = step_reply(out);
        }
        if (step == Step::Emitted) {
            return out;
        }
        if (step == Step::NeedMore) {
            break;
        }
    }
    return std::nullopt;
}

Framer::Step Framer::parse_frame(std::optional<Frame>& out) noexcept {
    const std::uint8_t lead = buffer_[head_];
    if (lead == kBurstOpen) {
        return scan_burst(out);
    }
    if (lead == kAsyncOpen) {
        return scan_async(out);
    }
    // Garbage: skip the whole run up to the next frame start in one step. While a reply is
    // expected only one byte goes, because the next one may be the reply's first byte.
    std::size_t end = head_ + 1;
    if (!expected_) {
        const std::size_t size = buffer_.size();
        const std::uint8_t* data = buffer_.data();
        while (end < size && kClasses[data[end]] != kFrameStart) {
            ++end;
        }
    }
    discard(end - head_);
    return Step::Consumed;
}

Framer::Step Framer::scan_burst(std::optional<Frame>& out) noexcept {
    const std::uint8_t* p = buffer_.data() + head_;
    const std::size_t avail = buffer_.size() - head_;
    const std::size_t limit = std::min(avail, kMaxBurstBytes);
    std::size_t i = std::max<std::size_t>(scan_, 1);
    for (; i < limit; ++i) {
        const std::uint8_t cls = kClasses[p[i]];
        if (cls == kHexDigit) {
            continue;
        }
        if (cls == kLowerHex) {
            scan_lower_ = true;
            continue;
        }
        if (p[i] != kBurstClose) {
            // A new frame start or a byte outside the alphabet: this frame was cut short.
            // Parsing resumes at the interrupting byte.
            truncate(i);
            return Step::Consumed;
        }
        const std::size_t length = i + 1;
        const auto layout = layout_for_length(length);
        if (!layout || scan_lower_ ||
            (config_.strict_manage_byte && !manage_matches(read_hex8(p + 7), *layout))) {
            ++stats_.invalid_frames;
            discard(length);
            return Step::Consumed;
        }
        out.emplace(decode_burst(p, *layout, config_.sample_msb_first));
        ++stats_.burst_frames;
        skipping_ = false;
        advance(length);
        return Step::Emitted;
    }
    if (i == kMaxBurstBytes) {
        // No `]` where the longest frame ends. Only the `[` is dropped: what follows it contains
        // no frame start, so the garbage skip removes it in one pass without a rescan.
        truncate(1);
        return Step::Consumed;
    }
    scan_ = i;
    return Step::NeedMore;
}

Framer::Step Framer::scan_async(std::optional<Frame>& out) noexcept {
    const std::uint8_t* p = buffer_.data() + head_;
    const std::size_t avail = buffer_.size() - head_;
    const std::size_t max_length = config_.max_async_bytes;
    const std::size_t limit = std::min(avail, max_length);
    std::size_t i = std::max<std::size_t>(scan_, 1);
    for (; i < limit; ++i) {
        const std::uint8_t c = p[i];
        if (c == kAsyncClose) {
            const std::size_t length = i + 1;
            const AsyncAnswer answer = decode_async(p, length);
            ++stats_.async_answers;
            if (!answer.parsed) {
                ++stats_.async_unparsed;
            }
            out.emplace(answer);
            skipping_ = false;
            advance(length);
            return Step::Emitted;
        }
        if (kClasses[c] == kFrameStart) {
            truncate(i);
            return Step::Consumed;
        }
    }
    if (i >= max_length) {
        // Longer than any answer we skip whole: the `{` was garbage (see scan_burst).
        truncate(1);
        return Step::Consumed;
    }
    scan_ = i;
    return Step::NeedMore;
}

Framer::Step Framer::step_reply(std::optional<Frame>& out) noexcept {
    const ReplySpec& spec = *expected_;
    const std::uint8_t lead = buffer_[head_];
    if (spec.first_bytes.any() && !spec.first_bytes.test(lead)) {
        // Not the reply: a burst/async frame in between, or a stray byte.
        return parse_frame(out);
    }
    const std::size_t length = std::min(spec.length, kMaxReplyBytes);
    if (buffered() < length) {
        return Step::NeedMore;
    }
    Reply reply;
    std::memcpy(reply.bytes.data(), buffer_.data() + head_, length);
    reply.size = static_cast<std::uint8_t>(length);
    out.emplace(reply);
    ++stats_.replies;
    expected_.reset();
    skipping_ = false;
    advance(length);
    return Step::Emitted;
}

Framer::Step Framer::step_text(std::optional<Frame>& out) noexcept {
    const std::uint8_t* p = buffer_.data() + head_;
    const std::size_t avail = buffer_.size() - head_;
    const std::size_t max_length = expected_->length;
    if (text_len_ == 0 && kClasses[p[0]] == kFrameStart) {
        // Text never starts with a delimiter: a frame arrived before the text.
        return parse_frame(out);
    }
    std::size_t i = text_len_;
    bool ended = false;
    while (i < max_length && i < avail) {
        const std::uint8_t c = p[i];
        if (!is_text_byte(c)) {
            if (i == 0) {
                discard(1);
                return Step::Consumed;
            }
            ended = true;  // the text ended without LF; the byte is parsed normally afterwards
            break;
        }
        ++i;
        if (c == '\n') {
            ended = true;
            break;
        }
    }
    text_len_ = i;
    if (!ended && i < max_length) {
        return Step::NeedMore;
    }
    expected_.reset();
    emit_text(out);
    return Step::Emitted;
}

}  // namespace zstar::driver
