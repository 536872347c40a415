// libFuzzer target: the configuration file parser and every key's validation (ConfigFile::parse,
// apply_pipeline_config, apply_daemon_config) on arbitrary text.
//
// The only exception allowed out is ConfigError (a clear message naming file:line); anything
// else, a crash, a hang or a huge allocation is a finding. A parsed file must be consistent:
// keys trimmed and non-empty, line numbers within the text, the same result on a second parse.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "config.hpp"
#include "fuzz_check.hpp"
#include "service.hpp"

namespace zstar::daemon {
namespace {

using fuzz::check;

void run(std::string_view input) {
    // Calibration keys name files that are read. Kernel files can block or never end (/dev/zero
    // is refused as not regular, but /proc/kmsg is a "regular" file that blocks), so inputs that
    // reach into them are skipped: the fuzzer must never read the machine's devices.
    for (const std::string_view root : {"/proc", "/sys", "/dev", "/run"}) {
        if (input.find(root) != std::string_view::npos) {
            return;
        }
    }
    const std::string text(input);
    ConfigFile file;
    try {
        file = ConfigFile::parse(text, "fuzz.ini");
    } catch (const ConfigError&) {
        return;
    }
    const auto lines = static_cast<int>(std::count(text.begin(), text.end(), '\n')) + 1;
    for (const auto& [key, entry] : file.entries) {
        check(!key.empty(), "empty key");
        check(key.front() != ' ' && key.back() != ' ' && key.back() != '\t', "untrimmed key");
        check(entry.line >= 1 && entry.line <= lines, "line number outside the text");
    }
    const ConfigFile again = ConfigFile::parse(text, "fuzz.ini");
    check(again.entries.size() == file.entries.size(), "second parse differs");

    core::PipelineConfig pipeline;
    try {
        apply_pipeline_config(file, pipeline);
    } catch (const ConfigError&) {
    }
    ServiceOptions options;
    std::string log_level;
    try {
        apply_daemon_config(file, options, log_level);
    } catch (const ConfigError&) {
    }
}

}  // namespace
}  // namespace zstar::daemon

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): bytes as text
    zstar::daemon::run(std::string_view(reinterpret_cast<const char*>(data), size));
    return 0;
}
