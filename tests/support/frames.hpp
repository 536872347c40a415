// Test helpers that spell receiver byte streams by hand (burst frames, replies).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace zstar::test {

struct FrameSample {
    std::array<int, 3> counts{};
    std::uint8_t data_status = 0x01;
};

/// "[tttttt mm samples ss]" with mm = rate << 6 | mode16 << 5 | sensor (rate from the count).
std::string burst_frame(std::uint32_t ticks,
                        unsigned sensor,
                        const std::vector<FrameSample>& samples,
                        std::uint8_t frame_status,
                        bool mode16 = false);

/// Four identical samples (8-bit layout unless mode16), the 120 Hz shape.
std::string rest_frame(std::uint32_t ticks,
                       unsigned sensor = 0,
                       std::array<int, 3> counts = {0, 0, 63},
                       std::uint8_t frame_status = 0,
                       bool mode16 = false);

std::vector<std::uint8_t> bytes(std::string_view text);

}  // namespace zstar::test
