// libFuzzer target: the self-calibration file's reader (parse_self_calibration_text, the `.self`
// file zstard reads at start) on arbitrary text, and what zstard does with a file it accepted:
// restore a sensor's rests into a SelfCalibrator and fit them.
//
// The only exception allowed out of the parser is std::runtime_error ("NAME:LINE: what"); a
// crash, a hang or a huge allocation is a finding. An accepted file must be consistent (sensors
// 0..15 each once, at most SelfCalibrator::kMaxRests rests of finite numbers with a deviation
// >= 0 and >= 1 sample, a refined calibration only with its bias and matrix), must survive the
// writer's round trip exactly (format_self_calibration then parse gives the same records), and
// restoring its rests must give a bounded store, a report that adds up and, when it engages, a
// finite calibration.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "zstar/core/calibration.hpp"
#include "zstar/core/self_calibrator.hpp"

#include "fuzz_check.hpp"

namespace zstar::core {
namespace {

using fuzz::check;

bool same(const SensorCalibration& a, const SensorCalibration& b) {
    return a.bias_g == b.bias_g && a.matrix == b.matrix && a.residual_g == b.residual_g;
}

void run(std::string_view input) {
    std::vector<SelfCalibrationRecord> records;
    try {
        records = parse_self_calibration_text(input, "fuzz.self");
    } catch (const std::runtime_error& e) {
        check(std::string_view(e.what()).starts_with("fuzz.self:"), "error without file:line");
        return;
    }
    for (std::size_t i = 0; i < records.size(); ++i) {
        const SelfCalibrationRecord& r = records[i];
        check(r.sensor <= 15, "sensor out of range");
        for (std::size_t j = 0; j < i; ++j) {
            check(records[j].sensor != r.sensor, "a sensor twice");
        }
        check(r.rests.size() <= SelfCalibrator::kMaxRests, "too many rests");
        check(r.base.bias_g.allFinite() && r.base.matrix.allFinite(), "non-finite base");
        for (const RestObservation& rest : r.rests) {
            check(rest.mean_g.allFinite(), "non-finite rest");
            check(rest.rms_dev_g >= 0, "negative deviation");
            check(rest.samples >= 1, "rest of no samples");
        }
        if (r.refined) {
            check(r.refined->bias_g.allFinite() && r.refined->matrix.allFinite() &&
                      std::isfinite(r.refined->residual_g),
                  "non-finite refined calibration");
        }
    }

    // The writer's round trip: 17 significant digits read back exactly.
    const std::string text = format_self_calibration(records);
    const std::vector<SelfCalibrationRecord> again = parse_self_calibration_text(text, "again");
    check(again.size() == records.size(), "round trip: sensors differ");
    for (std::size_t i = 0; i < records.size(); ++i) {
        check(again[i].sensor == records[i].sensor, "round trip: sensor");
        check(same(again[i].base, records[i].base), "round trip: base");
        check(again[i].rests == records[i].rests, "round trip: rests");
        check(again[i].refined.has_value() == records[i].refined.has_value() &&
                  (!records[i].refined || same(*again[i].refined, *records[i].refined)),
              "round trip: refined calibration");
    }

    // What zstard does with an accepted file: each sensor's rests restored into a calibrator on
    // the configured calibration (here none: the receiver's K), then fitted once.
    for (const SelfCalibrationRecord& r : records) {
        SelfCalibrator cal(SelfCalibrationConfig{}, SensorCalibration{});
        static_cast<void>(cal.restore(r.rests));
        const std::size_t kept = std::min(r.rests.size(), SelfCalibrationConfig{}.capacity);
        check(cal.rests().size() == kept, "restore: store not bounded");
        const SelfCalibrationReport& rep = cal.report();
        check(rep.rests + rep.rejected == kept, "restore: rests and rejected do not add up");
        check(rep.confidence >= 0 && rep.confidence <= 1, "restore: confidence outside [0, 1]");
        check(rep.fits <= 1, "restore: more than one fit");
        if (rep.engaged) {
            // A fresh calibrator engages only on a fit of its own that passes.
            check(rep.state == SelfCalibrationState::Ready && rep.fits == 1,
                  "restore: engaged without a passing fit");
            check(cal.calibration().bias_g.allFinite() && cal.calibration().matrix.allFinite(),
                  "restore: a non-finite calibration engaged");
        }
    }
}

}  // namespace
}  // namespace zstar::core

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast): bytes as text
    zstar::core::run(std::string_view(reinterpret_cast<const char*>(data), size));
    return 0;
}
