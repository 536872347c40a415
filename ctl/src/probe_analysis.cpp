// The probe's measurements: pure functions of frames and replies (probe.hpp).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include "zstar/driver/framer.hpp"

#include "probe.hpp"

namespace zstar::ctl {

namespace {

constexpr double kTickUs = 4.0;
constexpr double kPeriodTicks = 25000.0 / 3.0;  // 33.333 ms radio period
constexpr double kStandardGravity = 9.80665;

std::int16_t swap_bytes(std::int16_t v) noexcept {
    const auto u = static_cast<std::uint16_t>(v);
    return static_cast<std::int16_t>(static_cast<std::uint16_t>((u >> 8U) | (u << 8U)));
}

double magnitude_g(const std::array<std::int16_t, 3>& c, const ProbeCalibration& k) {
    double sum = 0;
    for (std::size_t a = 0; a < 3; ++a) {
        const double span = k.one_g.at(a) - k.zero_g.at(a);
        const double g = span == 0 ? 0 : (c.at(a) - k.zero_g.at(a)) / span;
        sum += g * g;
    }
    return std::sqrt(sum);
}

}  // namespace

StreamStats analyse_stream(const std::vector<ProbeFrame>& frames) {
    StreamStats st;
    st.frames = frames.size();
    std::map<unsigned, std::uint32_t> last_ticks;
    /// Per sensor: frames, and the spans they cover in ticks (unwrapped) and in host seconds.
    struct Span {
        std::uint64_t frames = 0;
        double ticks = 0;
        double first_arrival = 0;
        double last_arrival = 0;
    };
    std::map<unsigned, Span> per_sensor;
    double sum = 0;
    double sum_sq = 0;
    std::uint64_t steps = 0;
    std::uint8_t always = 0xFF;
    for (const ProbeFrame& f : frames) {
        st.sensors_seen = static_cast<std::uint16_t>(st.sensors_seen | (1U << (f.sensor & 15U)));
        Span& span = per_sensor[f.sensor];
        if (span.frames++ == 0) {
            span.first_arrival = f.arrival_s;
        }
        span.last_arrival = f.arrival_s;
        always &= f.status;
        if (std::find(st.samples_per_frame.begin(), st.samples_per_frame.end(), f.samples) ==
            st.samples_per_frame.end()) {
            st.samples_per_frame.push_back(f.samples);
        }
        if (!driver::manage_byte_matches(f.manage, f.mode16, f.samples)) {
            ++st.manage_mismatches;
        }
        const auto it = last_ticks.find(f.sensor);
        if (it != last_ticks.end()) {
            const double step = static_cast<double>((f.ticks - it->second) & 0xFFFFFFU);
            span.ticks += step;
            const auto periods = static_cast<std::uint64_t>(std::llround(step / kPeriodTicks));
            if (periods > 1) {
                st.lost_frames += periods - 1;
            }
            if (periods == 1) {  // jitter over regular steps only: a loss is not jitter
                sum += step;
                sum_sq += step * step;
                ++steps;
            }
        }
        last_ticks[f.sensor] = f.ticks;
    }
    st.status_always_set = frames.empty() ? 0 : always;
    std::sort(st.samples_per_frame.begin(), st.samples_per_frame.end());
    if (steps > 0) {
        const double mean = sum / static_cast<double>(steps);
        st.step_mean_us = mean * kTickUs;
        st.step_jitter_us =
            std::sqrt(std::max(0.0, sum_sq / static_cast<double>(steps) - mean * mean)) * kTickUs;
    }
    // (frames - 1) intervals over each sensor's span; a sensor seen once has no rate
    double device_sum = 0;
    double host_sum = 0;
    for (const auto& [sensor, span] : per_sensor) {
        const auto intervals = static_cast<double>(span.frames - 1);
        if (span.ticks > 0) {
            device_sum += intervals / (span.ticks * kTickUs * 1e-6);
        }
        const double host_span = span.last_arrival - span.first_arrival;
        if (host_span > 0) {
            host_sum += intervals / host_span;
        } else if (span.frames > 1) {
            host_sum += std::numeric_limits<double>::infinity();  // all in one read
        }
    }
    if (!per_sensor.empty()) {
        st.frame_rate_hz = device_sum / static_cast<double>(per_sensor.size());
        st.host_rate_hz = host_sum / static_cast<double>(per_sensor.size());
    }
    return st;
}

bool plausible_rate(const StreamStats& st) {
    return st.frame_rate_hz > 20 && st.frame_rate_hz < 40 &&
           st.host_rate_hz > st.frame_rate_hz / 2 && st.host_rate_hz < st.frame_rate_hz * 2;
}

bool ProbeCalibration::plausible() const {
    for (std::size_t a = 0; a < 3; ++a) {
        const double span = std::abs(one_g.at(a) - zero_g.at(a));
        // 8-bit: about 63 counts per g in the 1.5 g range, 16 in 6 g; 16-bit: 256 times that
        const double per_g = span > 1000 ? span / 256.0 : span;
        if (per_g < 10 || per_g > 100) {
            return false;
        }
    }
    return true;
}

bool ByteOrderVerdict::msb_first() const {
    return std::abs(msb_first_g - 1.0) <= std::abs(lsb_first_g - 1.0);
}

ByteOrderVerdict judge_sample_order(const std::vector<ProbeFrame>& frames16,
                                    const ProbeCalibration& k16) {
    ByteOrderVerdict v;
    double msb = 0;
    double lsb = 0;
    std::uint64_t n = 0;
    for (const ProbeFrame& f : frames16) {
        for (const auto& c : f.counts) {
            msb += magnitude_g(c, k16);
            lsb += magnitude_g({swap_bytes(c[0]), swap_bytes(c[1]), swap_bytes(c[2])}, k16);
            ++n;
        }
    }
    if (n > 0) {
        v.msb_first_g = msb / static_cast<double>(n);
        v.lsb_first_g = lsb / static_cast<double>(n);
    }
    return v;
}

std::optional<unsigned> ButtonBitFinder::feed(std::uint8_t status) {
    const auto live = static_cast<std::uint8_t>(status & ~ignore_);
    const auto rising = static_cast<std::uint8_t>(live & ~previous_);
    previous_ = live;
    if (!pressed_ && rising != 0) {
        for (unsigned bit = 0; bit < 8; ++bit) {
            if (((rising >> bit) & 1U) != 0U) {
                pressed_ = bit;  // the lowest if several rise at once
                break;
            }
        }
        return std::nullopt;
    }
    if (pressed_ && ((live >> *pressed_) & 1U) == 0U) {
        return pressed_;  // released: that bit followed the button
    }
    return std::nullopt;
}

void ButtonBitFinder::next(unsigned found_bit) {
    ignore_ = static_cast<std::uint8_t>(ignore_ | (1U << found_bit));
    pressed_.reset();
}

StillStats analyse_still(const std::vector<ProbeFrame>& frames,
                         unsigned sensor,
                         const ProbeCalibration& k) {
    StillStats st;
    std::array<double, 3> sum{};
    std::array<double, 3> sum_sq{};
    double g = 0;
    for (const ProbeFrame& f : frames) {
        if (f.sensor != sensor) {
            continue;
        }
        for (const auto& c : f.counts) {
            for (std::size_t a = 0; a < 3; ++a) {
                sum.at(a) += c.at(a);
                sum_sq.at(a) += static_cast<double>(c.at(a)) * c.at(a);
            }
            g += magnitude_g(c, k);
            ++st.samples;
        }
    }
    if (st.samples == 0) {
        return st;
    }
    const auto n = static_cast<double>(st.samples);
    for (std::size_t a = 0; a < 3; ++a) {
        const double mean = sum.at(a) / n;
        st.sd_counts.at(a) = std::sqrt(std::max(0.0, sum_sq.at(a) / n - mean * mean));
        const double span = std::abs(k.one_g.at(a) - k.zero_g.at(a));
        st.sd_ms2.at(a) = span == 0 ? 0 : st.sd_counts.at(a) / span * kStandardGravity;
    }
    st.mean_g = g / n;
    return st;
}

std::string probe_config_text(const ProbeFindings& f) {
    std::ostringstream out;
    out << "# zstard configuration written by `zstarctl probe`: only the keys whose measured "
           "value\n"
           "# differs from the default (daemon/CONFIG.md). Install as /etc/zstard/zstard.conf.\n";
    for (const std::string& note : f.notes) {
        out << "# " << note << '\n';
    }
    std::ostringstream daemon;
    if (f.usb_product_id && *f.usb_product_id != 0x0120) {
        std::array<char, 8> hex{};
        std::snprintf(hex.data(), hex.size(), "0x%04x", static_cast<unsigned>(*f.usb_product_id));
        daemon << "# " << f.pid_why << '\n' << "usb_product_ids = " << hex.data() << '\n';
    }
    if (!f.device.empty() && f.device != "auto") {
        daemon << "# " << f.device_why << '\n' << "device = " << f.device << '\n';
    }
    std::ostringstream receiver;
    if (f.ascii_index) {
        receiver << "# " << f.index_why << '\n' << "index_encoding = ascii\n";
    }
    if (!f.mask_msb_first) {
        receiver << "# " << f.mask_why << '\n' << "mask_msb_first = false\n";
    }
    if (f.sample_msb_first && !*f.sample_msb_first) {
        receiver << "# " << f.sample_why << '\n' << "sample_msb_first = false\n";
    }
    if (!f.strict_manage_byte) {
        receiver << "# " << f.manage_why << '\n' << "strict_manage_byte = false\n";
    }
    if (f.button_bits != std::array<std::uint8_t, 3>{0, 1, 2}) {
        receiver << "# " << f.buttons_why << '\n'
                 << "button_bits = " << unsigned{f.button_bits[0]} << ' '
                 << unsigned{f.button_bits[1]} << ' ' << unsigned{f.button_bits[2]} << '\n';
    }
    if (!daemon.str().empty()) {
        out << "\n[daemon]\n" << daemon.str();
    }
    if (!receiver.str().empty()) {
        out << "\n[receiver]\n" << receiver.str();
    }
    if (daemon.str().empty() && receiver.str().empty()) {
        out << "# Every measured choice is the default: zstard needs no configuration.\n";
    }
    return out.str();
}

}  // namespace zstar::ctl
