// Capture files: raw receiver bytes in both directions with monotonic timestamps (FORMAT in
// driver/CAPTURE.md). A file without the capture magic is read as raw receiver output.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <system_error>
#include <vector>

namespace zstar::driver {

enum class Direction : std::uint8_t {
    FromDevice = 0,  ///< bytes the receiver sent (rx)
    ToDevice = 1,    ///< bytes the host wrote (tx)
};

struct CaptureRecord {
    Direction direction = Direction::FromDevice;
    std::chrono::nanoseconds time{0};  ///< monotonic time since the capture started
    std::vector<std::byte> bytes;
};

/// Metadata, gpsd-style key: value pairs (device, firmware, rate_hz, recorded, notes ...).
using CaptureMetadata = std::map<std::string, std::string>;

/// Writes a capture. open() throws std::system_error on failure (setup); append() reports
/// runtime write errors through `ec` and never throws.
class CaptureWriter {
public:
    CaptureWriter() = default;
    void open(const std::string& path, const CaptureMetadata& metadata);
    void append(Direction direction,
                std::chrono::nanoseconds time,
                std::span<const std::byte> bytes,
                std::error_code& ec) noexcept;
    void flush() noexcept;
    [[nodiscard]] bool is_open() const noexcept { return out_.is_open(); }

private:
    std::ofstream out_;
};

/// Reads a whole capture or raw file into memory (captures are small). Throws
/// std::system_error (Errc::BadCapture or the OS error) naming the file and the offset.
struct Capture {
    bool raw = false;  ///< the file had no capture magic: one FromDevice record, time 0
    std::uint16_t version = 0;
    CaptureMetadata metadata;
    std::vector<CaptureRecord> records;

    static Capture load(const std::string& path);
    /// Parses bytes already in memory (`name` is used in error messages).
    static Capture parse(std::span<const std::byte> bytes, const std::string& name);
    /// Concatenation of all FromDevice bytes, in order.
    [[nodiscard]] std::vector<std::byte> device_bytes() const;
};

}  // namespace zstar::driver
