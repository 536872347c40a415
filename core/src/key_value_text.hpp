// The small text format of the calibration and self-calibration files: `key = value` lines,
// '#' comments and blank lines, numbers separated by blanks, and errors (std::runtime_error)
// that name the file and the line: "NAME:LINE: what".
#pragma once

#include <cstddef>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

namespace zstar::core::key_value_text {

/// `s` without leading and trailing blanks (space, tab, carriage return).
std::string_view trim(std::string_view s) noexcept;

/// Throws std::runtime_error("NAME:LINE: WHAT").
[[noreturn]] void fail_at(const std::string& name, int line, const std::string& what);

/// Exactly `count` finite numbers separated by blanks; otherwise fail_at naming `key`.
std::vector<double> numbers(std::string_view text,
                            std::size_t count,
                            const std::string& name,
                            int line,
                            std::string_view key);

/// Appends `key = v1 v2 ...\n`, each number with 17 significant digits (an exact round trip).
void append(std::string& out, std::string_view key, std::initializer_list<double> values);

/// Calls on_entry(line, key, value) for each `key = value` line of `text`, both trimmed, the
/// comments and blank lines skipped; a line without '=' is an error. Returns the number of
/// lines read (for an error about what was missing at the end).
template <typename OnEntry>
int for_each_entry(std::string_view text, const std::string& name, OnEntry&& on_entry) {
    int line_no = 0;
    while (!text.empty()) {
        const auto newline = text.find('\n');
        std::string_view line = text.substr(0, newline);
        text = newline == std::string_view::npos ? std::string_view() : text.substr(newline + 1);
        ++line_no;
        if (const auto hash = line.find('#'); hash != std::string_view::npos) {
            line = line.substr(0, hash);
        }
        line = trim(line);
        if (line.empty()) {
            continue;
        }
        const auto eq = line.find('=');
        if (eq == std::string_view::npos) {
            fail_at(name, line_no, "expected 'key = value', got '" + std::string(line) + "'");
        }
        on_entry(line_no, trim(line.substr(0, eq)), trim(line.substr(eq + 1)));
    }
    return line_no;
}

}  // namespace zstar::core::key_value_text
