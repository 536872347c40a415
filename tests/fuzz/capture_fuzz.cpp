// libFuzzer target: the capture reader (Capture::parse, both tail policies) and the offline
// decoder that zstar-replay runs after it (CaptureDecoder -> samples and gaps), on any file.
//
// Oracles: parse either throws std::system_error or returns records that fit in the input; the
// strict policy accepts exactly the files the tolerant one reads without a truncated tail, with
// the same records; a truncated tail ends the file; decoding never crashes and yields samples
// with sensor indices in range.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <system_error>

#include "zstar/driver/capture.hpp"
#include "zstar/driver/capture_decoder.hpp"
#include "zstar/sensors.hpp"

#include "fuzz_check.hpp"

namespace zstar::driver {
namespace {

using fuzz::check;

class SampleChecker final : public SampleSink {
public:
    void on_sample(const Sample& sample) override {
        check(sample.sensor < kMaxSensors, "sample from a sensor index out of range");
        check(sample.device_time.count() >= 0, "sample before its epoch started");
        ++samples_;
    }
    void on_gap(const Gap& gap) override {
        check(gap.sensor < kMaxSensors, "gap of a sensor index out of range");
        check(gap.lost_samples > 0, "a gap with nothing lost");
        check(gap.from <= gap.to, "a gap that ends before it starts");
    }

private:
    std::uint64_t samples_ = 0;
};

bool same_records(const Capture& a, const Capture& b) {
    if (a.records.size() != b.records.size() || a.metadata != b.metadata || a.raw != b.raw) {
        return false;
    }
    for (std::size_t i = 0; i < a.records.size(); ++i) {
        if (a.records[i].direction != b.records[i].direction ||
            a.records[i].time != b.records[i].time || a.records[i].bytes != b.records[i].bytes) {
            return false;
        }
    }
    return true;
}

}  // namespace
}  // namespace zstar::driver

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace zstar::driver;
    const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
    Capture capture;
    try {
        capture = Capture::parse(bytes, "fuzz.cap", TailPolicy::Accept);
    } catch (const std::system_error&) {
        // A damaged file is an error under either policy.
        bool strict_threw = false;
        try {
            static_cast<void>(Capture::parse(bytes, "fuzz.cap", TailPolicy::Strict));
        } catch (const std::system_error&) {
            strict_threw = true;
        }
        check(strict_threw, "strict accepted a capture that the tolerant reader refused");
        return 0;
    }
    std::size_t payload = 0;
    for (const auto& record : capture.records) {
        payload += record.bytes.size();
    }
    check(payload <= size, "records hold more bytes than the file");
    if (capture.truncated_tail) {
        check(capture.truncated_tail->offset + capture.truncated_tail->bytes == size,
              "a truncated tail that does not end the file");
        check(capture.truncated_tail->bytes > 0, "an empty truncated tail");
        check(!capture.truncation_warning("fuzz.cap").empty(), "no warning for a cut tail");
        bool strict_threw = false;
        try {
            static_cast<void>(Capture::parse(bytes, "fuzz.cap", TailPolicy::Strict));
        } catch (const std::system_error&) {
            strict_threw = true;
        }
        check(strict_threw, "strict accepted a capture with a cut last record");
    } else {
        check(capture.truncation_warning("fuzz.cap").empty(), "a warning with nothing cut");
        const Capture strict = Capture::parse(bytes, "fuzz.cap", TailPolicy::Strict);
        check(same_records(capture, strict), "strict and tolerant readers disagree");
    }

    // What zstar-replay does next, in both layouts.
    for (const bool mode16 : {false, true}) {
        ReceiverConfig config;
        config.mode16 = mode16;
        CaptureDecoder decoder(config);
        SampleChecker sink;
        decoder.decode(capture, sink);
        check(decoder.framer_stats().bytes_in <= payload, "decoder read more than the records");
    }
    return 0;
}
