// libFuzzer target: LineDecoder + parse_request on arbitrary client bytes, with invariant oracles.
//
// Input layout (see README.md): byte 0 bits 0-1 pick the line cap (4096, 16, 64, 1), the rest is
// the client's byte stream. It is decoded once whole and once in pseudo-random chunks; both must
// give the same items, every line must respect the cap, memory stays bounded, and every line's
// parse result must be within its documented ranges.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "zstar/proto/requests.hpp"

#include "fuzz_check.hpp"

namespace zstar::proto {
namespace {

using fuzz::check;

void check_request(const std::string& line) {
    const Request r = parse_request(line);
    if (const auto* w = std::get_if<WatchRequest>(&r)) {
        if (w->sensor) {
            check(*w->sensor >= -1 && *w->sensor <= 15, "WATCH sensor out of range");
        }
        if (w->rate) {
            check(std::isfinite(*w->rate) && *w->rate >= 0 && *w->rate <= 1000,
                  "WATCH rate out of range");
        }
    } else if (const auto* st = std::get_if<StrokesRequest>(&r)) {
        check(!st->last || *st->last >= 1, "STROKES last out of range");
        if (st->sensor) {
            check(*st->sensor >= -1 && *st->sensor <= 15, "STROKES sensor out of range");
        }
    } else if (const auto* b = std::get_if<BadRequest>(&r)) {
        check(b->reason.size() <= 128, "ERROR reason too long");
        for (char c : b->reason) {
            check(c >= 0x20 && c < 0x7F, "ERROR reason not printable ASCII");
        }
    }
}

struct Decoded {
    std::vector<LineDecoder::Item> items;
};

void drain(LineDecoder& d, std::size_t cap, Decoded& out) {
    while (auto item = d.next()) {
        if (item->status == LineDecoder::Status::Line) {
            check(item->line.size() <= cap, "line longer than the cap");
            check(item->line.find('\n') == std::string::npos, "newline inside a line");
            check_request(item->line);
        } else {
            check(item->line.empty(), "Overlong item with text");
        }
        out.items.push_back(std::move(*item));
    }
    // After draining, only the incomplete line is held (plus one byte for a '\r').
    check(d.buffered() <= cap + 1, "buffered() above the cap");
}

}  // namespace
}  // namespace zstar::proto

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace zstar::proto;
    if (size == 0) {
        return 0;
    }
    static constexpr std::size_t kCaps[] = {kMaxRequestBytes, 16, 64, 1};
    const std::size_t cap = kCaps[data[0] & 0x03U];
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): bytes as chars
    const std::span<const char> stream(reinterpret_cast<const char*>(data + 1), size - 1);

    LineDecoder whole(cap);
    Decoded a;
    whole.feed(stream);
    drain(whole, cap, a);

    LineDecoder chunked(cap);
    Decoded b;
    std::uint32_t rng = 0x9E3779B9U ^ static_cast<std::uint32_t>(size);
    for (std::size_t pos = 0; pos < stream.size();) {
        rng = rng * 1664525U + 1013904223U;
        const std::size_t n = std::min<std::size_t>(1 + (rng >> 24U) % 40, stream.size() - pos);
        chunked.feed(stream.subspan(pos, n));
        drain(chunked, cap, b);
        pos += n;
    }
    check(a.items.size() == b.items.size(), "chunking changed the item count");
    for (std::size_t i = 0; i < a.items.size(); ++i) {
        check(a.items[i].status == b.items[i].status && a.items[i].line == b.items[i].line,
              "chunking changed an item");
    }
    check(whole.buffered() == chunked.buffered(), "chunking changed buffered()");
    check(whole.skipping() == chunked.skipping(), "chunking changed skipping()");
    return 0;
}
