// The calibration files' text format (key_value_text.hpp).
#include "key_value_text.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <system_error>

namespace zstar::core::key_value_text {

std::string_view trim(std::string_view s) noexcept {
    const auto first = s.find_first_not_of(" \t\r");
    if (first == std::string_view::npos) {
        return {};
    }
    const auto last = s.find_last_not_of(" \t\r");
    return s.substr(first, last - first + 1);
}

void append(std::string& out, std::string_view key, std::initializer_list<double> values) {
    out += key;
    out += " =";
    for (const double v : values) {
        char text[32];
        const int n = std::snprintf(text, sizeof text, " %.17g", v);
        out.append(text, static_cast<std::size_t>(std::clamp(n, 0, 31)));
    }
    out += '\n';
}

void fail_at(const std::string& name, int line, const std::string& what) {
    throw std::runtime_error(name + ":" + std::to_string(line) + ": " + what);
}

std::vector<double> numbers(std::string_view text,
                            std::size_t count,
                            const std::string& name,
                            int line,
                            std::string_view key) {
    std::vector<double> values;
    std::size_t pos = 0;
    while (true) {
        while (pos < text.size() && (text[pos] == ' ' || text[pos] == '\t')) {
            ++pos;
        }
        if (pos >= text.size()) {
            break;
        }
        double v = 0.0;
        const char* begin = text.data() + pos;
        const char* end = text.data() + text.size();
        const auto [ptr, ec] = std::from_chars(begin, end, v);
        if (ec != std::errc{} || (ptr != end && *ptr != ' ' && *ptr != '\t')) {
            fail_at(name,
                    line,
                    std::string("'") + std::string(key) + "': not a number: '" +
                        std::string(trim(text.substr(pos))) + "'");
        }
        if (!std::isfinite(v)) {
            fail_at(name, line, std::string("'") + std::string(key) + "': value is not finite");
        }
        values.push_back(v);
        pos = static_cast<std::size_t>(ptr - text.data());
    }
    if (values.size() != count) {
        fail_at(name,
                line,
                std::string("'") + std::string(key) + "' needs " + std::to_string(count) +
                    " numbers, got " + std::to_string(values.size()));
    }
    return values;
}

}  // namespace zstar::core::key_value_text
