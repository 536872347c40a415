// Raw receiver recordings made offline: the stick emulator's burst stream for a sample source,
// optionally with faults, byte for byte what a stick sends in burst mode (the format of the
// shared datasets' *.raw files, which zstar-replay and zstar-dump read).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "zstar/fake/fault_injector.hpp"
#include "zstar/fake/stick_emulator.hpp"

namespace zstar::fake {

/// How record_raw() runs the emulator.
struct RawRecordingOptions {
    bool mode16 = false;                ///< 16-bit frame layout: the host sends `r`, not `R`
    std::uint16_t burst_mask = 0x0001;  ///< the sensors asked to burst (`X`'s mask)
    /// Lost, garbled and cut frames, applied to every period by a FaultInjector (slow_drip is a
    /// pacing fault and means nothing here). All zero: the bytes pass untouched.
    Faults faults;
    /// Stop after this many radio periods at most. Unset: when the source is exhausted (an
    /// endless source then never stops).
    std::optional<std::uint64_t> max_periods;
};

/// A recording and what went into it.
struct RawRecording {
    std::vector<std::uint8_t> bytes;  ///< the receiver's bytes, from its first frame on
    std::uint64_t periods = 0;        ///< radio periods produced, lost frames' included
    FaultCounts faults;               ///< frames dropped, truncated, garbage bursts
};

/// Powers up a StickEmulator on `source` with `stick`, starts bursting as a host would (`R` or
/// `r`, then `X` with the mask; their replies are not part of the recording), and collects one
/// radio period after another until the source is exhausted or max_periods. Sans-I/O and
/// deterministic: the same source and options give the same bytes.
[[nodiscard]] RawRecording record_raw(SampleSource source,
                                      const RawRecordingOptions& options = {},
                                      const StickConfig& stick = {});

}  // namespace zstar::fake
