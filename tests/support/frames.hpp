// Test helpers that spell receiver byte streams by hand (burst frames, replies).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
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

/// What a minimal stick answers to the driver's start-up commands (8-bit, sensor 0 connected,
/// identification and the default `K`): `R` N, `C` c, `n` 00 00 01, `N` i -> n i, `W`, `K`,
/// `X` mask -> x 00 01. It sends no frames of its own; a test adds them.
std::vector<std::uint8_t> mini_stick(std::span<const std::uint8_t> in);

}  // namespace zstar::test
