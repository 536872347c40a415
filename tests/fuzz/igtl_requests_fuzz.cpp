// libFuzzer target: zstar::igtl::RequestReader on arbitrary client bytes, with invariant oracles.
//
// Input layout (see README.md): byte 0 picks the limits, whether CRCs are repaired and the chunk
// sizes; the rest is the client's byte stream. It is read three ways: whole in one feed(), in
// pseudo-random chunks, and by an independent reference walk of the stream written from the
// standard (big-endian 58-byte headers, the library's crc64). All three must agree on every
// request and error, the stats and pending_bytes(); memory held stays within the limits, and after
// a fatal error nothing more is read.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <igtl_util.h>

#include "zstar/igtl/request_reader.hpp"

#include "fuzz_check.hpp"

#include <sanitizer/allocator_interface.h>

namespace zstar::igtl {
namespace {

using fuzz::check;

// --- heap accounting of the reader (ASan's malloc/free hooks) ----------------------------------
// Counted only while the reader runs, not while the visitor records what it was given.

bool g_counting = false;
std::int64_t g_live = 0;    // bytes allocated by the reader and not yet freed
std::size_t g_largest = 0;  // the largest single allocation

void on_malloc(const volatile void* /*ptr*/, std::size_t size) {
    if (g_counting) {
        g_live += static_cast<std::int64_t>(size);
        g_largest = std::max(g_largest, size);
    }
}

void on_free(const volatile void* ptr) {
    if (g_counting && ptr != nullptr) {
        g_live -= static_cast<std::int64_t>(__sanitizer_get_allocated_size(ptr));
    }
}

class CountingScope {
public:
    explicit CountingScope(bool on) noexcept
        : saved_(g_counting) {
        g_counting = on;
    }
    ~CountingScope() { g_counting = saved_; }
    CountingScope(const CountingScope&) = delete;
    CountingScope& operator=(const CountingScope&) = delete;

private:
    bool saved_;
};

// --- what the reader reported ------------------------------------------------------------------

struct Event {
    bool error = false;
    ReadError code = ReadError::BadCrc;
    RequestType type = RequestType::Other;
    std::string type_name;
    std::string device_name;
    std::uint16_t header_version = 0;
    std::uint64_t body_size = 0;
    std::int32_t resolution_ms = 0;
    std::string detail;

    bool operator==(const Event&) const = default;
};

bool printable(std::string_view s) {
    return std::all_of(s.begin(), s.end(), [](char c) { return c >= 0x20 && c < 0x7F; });
}

class Recorder : public RequestVisitor {
public:
    explicit Recorder(const ReaderLimits& limits)
        : limits_(limits) {}

    void on_request(const Request& r) override {
        const CountingScope off(false);
        check(r.type != RequestType::Other, "an Other request was delivered");
        check(r.type_name.size() <= kTypeNameSize && printable(r.type_name),
              "type_name not printable or too long");
        check(r.device_name.size() <= kDeviceNameSize, "device_name longer than 20");
        check(r.device_name.find('\0') == std::string::npos, "NUL inside device_name");
        check(r.body_size <= limits_.max_body_bytes, "request with a body over max_body_bytes");
        check(r.header_version != 0, "version 0 request");
        check(r.type == RequestType::StartTracking || r.resolution_ms == 0,
              "resolution set on a request other than STT_TDATA");
        events.push_back({false,
                          ReadError::BadCrc,
                          r.type,
                          r.type_name,
                          r.device_name,
                          r.header_version,
                          r.body_size,
                          r.resolution_ms,
                          ""});
    }

    void on_error(ReadError e, std::string_view detail) override {
        const CountingScope off(false);
        check(!detail.empty() && detail.size() <= 128, "error detail empty or too long");
        check(printable(detail), "error detail not printable (log injection)");
        check(!to_string(e).empty(), "error without a name");
        Event ev;
        ev.error = true;
        ev.code = e;
        ev.detail = std::string(detail);
        events.push_back(std::move(ev));
    }

    std::vector<Event> events;

private:
    ReaderLimits limits_;
};

// --- the reference walk ------------------------------------------------------------------------

std::uint64_t be(std::span<const std::uint8_t> b, std::size_t at, std::size_t n) {
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < n; ++i) {
        v = (v << 8U) | b[at + i];
    }
    return v;
}

std::uint64_t crc_of(std::span<const std::uint8_t> body) {
    // crc64 takes a non-const pointer but only reads (igtl_util.c).
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-const-cast)
    return crc64(const_cast<std::uint8_t*>(body.data()), body.size(), crc64(nullptr, 0, 0ULL));
}

struct Expected {
    std::vector<Event> events;  // errors without their detail (compared by code)
    ReaderStats stats;
    std::size_t pending = 0;
    bool failed = false;
    bool body_in_flight = false;  // a kept body started, not complete
};

RequestType type_named(std::string_view raw) {
    // Up to the first NUL, as sent; the known names are all printable, so sanitising cannot
    // turn another name into one of them.
    if (raw == "GET_STATUS") {
        return RequestType::GetStatus;
    }
    if (raw == "GET_TRANS" || raw == "GET_TRANSFOR") {
        return RequestType::GetTransform;
    }
    if (raw == "GET_CAPABIL" || raw == "GET_CAPABILI") {
        return RequestType::GetCapability;
    }
    if (raw == "STT_TDATA") {
        return RequestType::StartTracking;
    }
    if (raw == "STP_TDATA") {
        return RequestType::StopTracking;
    }
    return RequestType::Other;
}

std::string_view field(std::span<const std::uint8_t> b, std::size_t at, std::size_t size) {
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): bytes as chars
    const std::string_view f(reinterpret_cast<const char*>(b.data() + at), size);
    return f.substr(0, std::min(f.find('\0'), f.size()));
}

Expected reference(std::span<const std::uint8_t> s, const ReaderLimits& limits) {
    Expected x;
    const auto error = [&](ReadError e) {
        Event ev;
        ev.error = true;
        ev.code = e;
        x.events.push_back(ev);
        ++x.stats.errors;
    };
    std::size_t pos = 0;
    while (true) {
        if (s.size() - pos < kHeaderSize) {
            x.pending = s.size() - pos;
            return x;
        }
        const auto version = static_cast<std::uint16_t>(be(s, pos, 2));
        const std::string_view type_raw = field(s, pos + 2, kTypeNameSize);
        const std::string_view device = field(s, pos + 14, kDeviceNameSize);
        const std::uint64_t size = be(s, pos + 42, 8);
        const std::uint64_t crc = be(s, pos + 50, 8);
        pos += kHeaderSize;
        ++x.stats.messages;
        if (version == 0) {
            error(ReadError::BadVersion);
            x.failed = true;
            return x;
        }
        if (size > limits.max_skip_bytes) {
            error(ReadError::SkipTooLarge);
            x.failed = true;
            return x;
        }
        const RequestType type = type_named(type_raw);
        const std::size_t left = s.size() - pos;
        if (type == RequestType::Other || size > limits.max_body_bytes) {
            if (type == RequestType::Other) {
                ++x.stats.skipped;
            } else {
                error(ReadError::BodyTooLarge);
            }
            if (size > left) {
                x.stats.bytes_skipped += left;
                x.pending = kHeaderSize;
                return x;
            }
            x.stats.bytes_skipped += size;
            pos += static_cast<std::size_t>(size);
            continue;
        }
        const auto n = static_cast<std::size_t>(size);
        if (n > left) {
            x.pending = kHeaderSize + left;
            x.body_in_flight = true;
            return x;
        }
        const auto body = s.subspan(pos, n);
        pos += n;
        if (n > 0 && crc_of(body) != crc) {
            error(ReadError::BadCrc);
            continue;
        }
        std::int32_t resolution = 0;
        if (type == RequestType::StartTracking && version == 1) {
            if (n < 36) {
                error(ReadError::BadBody);
                continue;
            }
            resolution = static_cast<std::int32_t>(static_cast<std::uint32_t>(be(body, 0, 4)));
        }
        Event ev;
        ev.type = type;
        for (const char c : type_raw) {
            ev.type_name.push_back(c >= 0x20 && c < 0x7F ? c : '?');
        }
        ev.device_name = std::string(device);
        ev.header_version = version;
        ev.body_size = size;
        ev.resolution_ms = resolution;
        x.events.push_back(ev);
        ++x.stats.requests;
    }
}

/// Rewrites the CRC of every complete message so that bodies get past the check.
void repair_crcs(std::vector<std::uint8_t>& s) {
    std::size_t pos = 0;
    while (s.size() - pos >= kHeaderSize) {
        const std::uint64_t size = be(s, pos + 42, 8);
        if (size > s.size() - pos - kHeaderSize) {
            return;
        }
        const auto n = static_cast<std::size_t>(size);
        const std::uint64_t crc =
            crc_of(std::span<const std::uint8_t>(s).subspan(pos + kHeaderSize, n));
        for (std::size_t i = 0; i < 8; ++i) {
            s[pos + 50 + i] = static_cast<std::uint8_t>((crc >> (56U - 8U * i)) & 0xFFU);
        }
        pos += kHeaderSize + n;
    }
}

// --- running the reader ------------------------------------------------------------------------

struct Run {
    std::vector<Event> events;
    ReaderStats stats;
    std::size_t pending = 0;
    bool failed = false;
};

bool same_stats(const ReaderStats& a, const ReaderStats& b) {
    return a.messages == b.messages && a.requests == b.requests && a.skipped == b.skipped &&
           a.bytes_skipped == b.bytes_skipped && a.errors == b.errors;
}

void check_after_feed(const RequestReader& reader, const ReaderLimits& limits, bool returned) {
    check(returned == !reader.failed(), "feed() result != !failed()");
    check(reader.pending_bytes() <= limits.max_body_bytes + kHeaderSize,
          "pending_bytes above max_body_bytes + header");
    const std::size_t heap_cap = limits.max_body_bytes + 512;
    check(g_live >= 0 && static_cast<std::size_t>(g_live) <= heap_cap,
          "reader holds more heap than max_body_bytes + 512");
    check(g_largest <= std::max<std::size_t>(limits.max_body_bytes, 512),
          "an allocation larger than max_body_bytes");
    const ReaderStats& st = reader.stats();
    const std::uint64_t settled = st.requests + st.skipped + st.errors;
    // A message is counted when its header is complete, and settled (request, skip or error)
    // then or when its kept body is complete: at most one is in flight.
    check(settled == st.messages || settled + 1 == st.messages, "stats do not add up");
    check(settled == st.messages || reader.pending_bytes() >= kHeaderSize,
          "a message in flight without its header pending");
}

void check_dead(RequestReader& reader, Recorder& rec) {
    // After a fatal error: nothing is read, nothing reported, nothing changes.
    const ReaderStats before = reader.stats();
    const std::size_t pending = reader.pending_bytes();
    const std::size_t events = rec.events.size();
    static constexpr std::array<std::uint8_t, kHeaderSize> kGetStatus = [] {
        std::array<std::uint8_t, kHeaderSize> h{};
        h[1] = 1;
        const char* name = "GET_STATUS";
        for (std::size_t i = 0; name[i] != '\0'; ++i) {
            h[2 + i] = static_cast<std::uint8_t>(name[i]);
        }
        return h;
    }();
    bool returned = true;
    {
        const CountingScope on(true);
        returned = reader.feed(kGetStatus, rec);
    }
    check(!returned, "feed() true after a fatal error");
    check(rec.events.size() == events, "events after a fatal error");
    check(same_stats(before, reader.stats()), "stats changed after a fatal error");
    check(reader.pending_bytes() == pending, "pending_bytes changed after a fatal error");
}

/// Feeds `s` in chunks of 1..max_chunk bytes (0: all of it in one call).
Run run(std::span<const std::uint8_t> s,
        const ReaderLimits& limits,
        std::size_t max_chunk,
        std::uint32_t seed) {
    RequestReader reader(limits);
    Recorder rec(limits);
    g_live = 0;
    g_largest = 0;
    std::uint32_t rng = seed;
    for (std::size_t pos = 0; pos < s.size();) {
        rng = rng * 1664525U + 1013904223U;
        const std::size_t n =
            max_chunk == 0 ? s.size()
                           : std::min<std::size_t>(1 + (rng >> 8U) % max_chunk, s.size() - pos);
        const bool was_failed = reader.failed();
        const std::size_t events = rec.events.size();
        bool returned = false;
        {
            const CountingScope on(true);
            returned = reader.feed(s.subspan(pos, n), rec);
        }
        if (was_failed) {
            check(!returned && rec.events.size() == events, "read on after a fatal error");
        }
        check_after_feed(reader, limits, returned);
        pos += n;
    }
    if (reader.failed()) {
        check(!rec.events.empty() && rec.events.back().error && is_fatal(rec.events.back().code),
              "failed without a fatal error last");
        check_dead(reader, rec);
    }
    for (std::size_t i = 0; i + 1 < rec.events.size(); ++i) {
        check(!rec.events[i].error || !is_fatal(rec.events[i].code),
              "an event after a fatal error");
    }
    return {std::move(rec.events), reader.stats(), reader.pending_bytes(), reader.failed()};
}

bool matches(const Run& r, const Expected& x) {
    if (r.events.size() != x.events.size() || !same_stats(r.stats, x.stats) ||
        r.pending != x.pending || r.failed != x.failed) {
        return false;
    }
    for (std::size_t i = 0; i < r.events.size(); ++i) {
        Event got = r.events[i];
        got.detail.clear();  // the reference does not write log text
        if (!(got == x.events[i])) {
            return false;
        }
    }
    return true;
}

constexpr std::array<std::size_t, 4> kMaxBody{4096, 0, 36, 200};
constexpr std::array<std::uint64_t, 4> kMaxSkip{16ULL << 20U, 0, 100, 10000};

}  // namespace
}  // namespace zstar::igtl

extern "C" int LLVMFuzzerInitialize(int* /*argc*/, char*** /*argv*/) {
    __sanitizer_install_malloc_and_free_hooks(zstar::igtl::on_malloc, zstar::igtl::on_free);
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace zstar::igtl;
    if (size == 0) {
        return 0;
    }
    const std::uint8_t config = data[0];
    ReaderLimits limits;
    limits.max_body_bytes = kMaxBody[config & 0x03U];
    limits.max_skip_bytes = kMaxSkip[(config >> 2U) & 0x03U];
    std::vector<std::uint8_t> stream(data + 1, data + size);
    if ((config & 0x10U) != 0) {
        repair_crcs(stream);
    }
    const std::size_t max_chunk = std::size_t{1} << ((config >> 5U) & 0x07U);  // 1..128

    const Expected want = reference(stream, limits);
    check(want.stats.messages == want.stats.requests + want.stats.skipped + want.stats.errors +
                                     (want.body_in_flight ? 1U : 0U),
          "reference stats do not add up");

    const Run whole = run(stream, limits, 0, 0);
    check(matches(whole, want), "one feed() disagrees with the reference walk");

    const Run chunked =
        run(stream, limits, max_chunk, 0x9E3779B9U ^ static_cast<std::uint32_t>(size));
    check(chunked.events == whole.events, "chunking changed the events");
    check(same_stats(chunked.stats, whole.stats), "chunking changed the stats");
    check(chunked.pending == whole.pending && chunked.failed == whole.failed,
          "chunking changed pending_bytes or failed");
    return 0;
}
