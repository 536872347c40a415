// Hand-spelled receiver streams for tests.
#include "frames.hpp"

#include <cstdio>

namespace zstar::test {
namespace {

void hex(std::string& out, unsigned value, int digits) {
    static constexpr char kDigits[] = "0123456789ABCDEF";
    for (int i = digits - 1; i >= 0; --i) {
        out.push_back(kDigits[(value >> (4 * static_cast<unsigned>(i))) & 0xFU]);
    }
}

}  // namespace

std::string burst_frame(std::uint32_t ticks,
                        unsigned sensor,
                        const std::vector<FrameSample>& samples,
                        std::uint8_t frame_status,
                        bool mode16) {
    const unsigned rate = samples.size() == 4 ? 2U : samples.size() == 2 ? 1U : 0U;
    std::string out = "[";
    hex(out, ticks & 0xFFFFFFU, 6);
    hex(out, (rate << 6U) | (mode16 ? 0x20U : 0U) | (sensor & 0x0FU), 2);
    for (const auto& s : samples) {
        for (int c : s.counts) {
            if (mode16) {
                hex(out, static_cast<unsigned>(c * 256) & 0xFFFFU, 4);
            } else {
                hex(out, static_cast<unsigned>(c) & 0xFFU, 2);
            }
        }
        hex(out, s.data_status, 2);
    }
    hex(out, frame_status, 2);
    out.push_back(']');
    return out;
}

std::string rest_frame(std::uint32_t ticks,
                       unsigned sensor,
                       std::array<int, 3> counts,
                       std::uint8_t frame_status,
                       bool mode16) {
    const FrameSample s{counts, 0x01};
    return burst_frame(ticks, sensor, {s, s, s, s}, frame_status, mode16);
}

std::vector<std::uint8_t> bytes(std::string_view text) {
    return {text.begin(), text.end()};
}

std::vector<std::uint8_t> mini_stick(std::span<const std::uint8_t> in) {
    std::vector<std::uint8_t> out;
    for (std::size_t i = 0; i < in.size(); ++i) {
        switch (in[i]) {
            case 'R':
                out.push_back('N');
                break;
            case 'C':
                out.push_back('c');
                break;
            case 'n':
                out.insert(out.end(), {0x00, 0x00, 0x01});
                break;
            case 'N':
                out.push_back('n');
                out.push_back(i + 1 < in.size() ? in[++i] : 0);
                break;
            case 'W':
                out.insert(out.end(), {0x02, 0x01, 0x00, 0x03, 0x00});
                break;
            case 'K':
                out.insert(out.end(), {'X', 0x00, 0x3F, 'Y', 0x00, 0x3F, 'Z', 0x00, 0x3F});
                break;
            case 'X':
                out.insert(out.end(), {'x', 0x00, 0x01});
                i += 2;
                break;
            default:
                break;
        }
    }
    return out;
}

}  // namespace zstar::test
