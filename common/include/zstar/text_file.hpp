// Small text files (configuration, calibration) read and written by the programs, never by the
// libraries: core parses and formats the text, zstard and zstarctl open the files.
#pragma once

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

namespace zstar {

/// The whole of a small text file. A device node, FIFO or huge file named by mistake gives an
/// error before any read, so that loading can neither block nor fill memory. Throws
/// std::runtime_error naming the file ("x.cal: not a regular file", "x.cal: 2000000 bytes, too
/// large for a calibration file (at most 64 KiB)", "x.cal: cannot open: No such file...").
/// `what` names the kind of file in the message.
inline std::string read_text_file(const std::string& path,
                                  std::uintmax_t max_bytes,
                                  std::string_view what) {
    std::error_code ec;
    const auto status = std::filesystem::status(path, ec);
    if (!ec && std::filesystem::exists(status) && !std::filesystem::is_regular_file(status)) {
        throw std::runtime_error(path + ": not a regular file");
    }
    if (const auto size = std::filesystem::file_size(path, ec); !ec && size > max_bytes) {
        throw std::runtime_error(path + ": " + std::to_string(size) + " bytes, too large for a " +
                                 std::string(what) + " (at most " +
                                 std::to_string(max_bytes / 1024) + " KiB)");
    }
    errno = 0;
    std::ifstream in(path);
    if (!in) {
        const int err = errno;
        throw std::runtime_error(
            path + ": cannot open " + std::string(what) +
            (err != 0 ? std::string(": ") + std::strerror(err) : std::string()));
    }
    std::ostringstream text;
    text << in.rdbuf();
    if (in.bad()) {
        throw std::runtime_error(path + ": read failed");
    }
    return text.str();
}

/// Writes `text` to `path` (created or replaced). Throws std::runtime_error naming the file.
inline void write_text_file(const std::string& path, std::string_view text) {
    errno = 0;
    std::ofstream out(path, std::ios::out | std::ios::trunc);
    if (!out) {
        const int err = errno;
        throw std::runtime_error(
            path + ": cannot open for writing" +
            (err != 0 ? std::string(": ") + std::strerror(err) : std::string()));
    }
    out << text;
    out.flush();
    if (!out) {
        throw std::runtime_error(path + ": write failed");
    }
}

}  // namespace zstar
