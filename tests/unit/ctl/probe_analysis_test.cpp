// The probe's measurements without a port: stream statistics, the 16-bit byte order by the
// at-rest magnitude, the button bit finder, noise, and the config text with only changed keys.
#include <cmath>

#include <gtest/gtest.h>

#include "probe.hpp"

namespace zstar::ctl {
namespace {

ProbeFrame frame(std::uint32_t ticks,
                 std::uint8_t status = 0,
                 std::array<std::int16_t, 3> c = {0, 0, 63}) {
    ProbeFrame f;
    f.ticks = ticks;
    f.manage = 0x80;  // rate bits 10: four samples, 8-bit, sensor 0
    f.samples = 4;
    f.status = status;
    f.counts.assign(4, c);
    return f;
}

TEST(ProbeAnalysisTest, StreamStatsCountRateStepJitterAndLosses) {
    std::vector<ProbeFrame> frames;
    std::uint32_t t = 0xFFF000;  // wraps at 24 bits on the way
    const std::uint32_t steps[] = {8333, 8333, 8334, 8333, 8333 * 3, 8334, 8333};
    frames.push_back(frame(t));
    for (std::uint32_t s : steps) {
        t = (t + s) & 0xFFFFFFU;
        frames.push_back(frame(t));
        frames.back().arrival_s = 0.05 * static_cast<double>(frames.size() - 1);
    }
    const StreamStats st = analyse_stream(frames);
    EXPECT_EQ(st.frames, 8U);
    // 7 intervals in 74999 ticks of 4 us: two frames lost of 10 lower the rate to 23.3/s
    EXPECT_NEAR(st.frame_rate_hz, 7.0 / (74999 * 4e-6), 1e-9);
    EXPECT_NEAR(st.host_rate_hz, 7.0 / 0.35, 1e-9);  // read 50 ms apart
    EXPECT_TRUE(plausible_rate(st));
    EXPECT_EQ(st.lost_frames, 2U);
    EXPECT_NEAR(st.step_mean_us, 33333.0, 2.0);
    EXPECT_LT(st.step_jitter_us, 3.0);
    EXPECT_EQ(st.samples_per_frame, std::vector<unsigned>{4});
    EXPECT_EQ(st.manage_mismatches, 0U);
    EXPECT_EQ(st.sensors_seen, 1U);

    frames[3].manage = 0x20;  // says 16-bit, one sample: contradicts the 8-bit 4-sample length
    EXPECT_EQ(analyse_stream(frames).manage_mismatches, 1U);
}

TEST(ProbeAnalysisTest, TheRateNeedsBothClocks) {
    // Timestamps 33.3 ms apart: 30/s by the stick's clock, whatever the host saw.
    std::vector<ProbeFrame> frames;
    for (std::uint32_t i = 0; i < 31; ++i) {
        frames.push_back(frame(i * 25000 / 3));
        frames.back().arrival_s = i / 30.0;
    }
    EXPECT_NEAR(analyse_stream(frames).frame_rate_hz, 30.0, 0.01);
    EXPECT_TRUE(plausible_rate(analyse_stream(frames)));
    // A loaded host read them in bunches, late: still a stick at 30/s.
    for (std::size_t i = 0; i < frames.size(); ++i) {
        frames[i].arrival_s = 0.3 + 0.2 * static_cast<double>(i / 6);
    }
    EXPECT_TRUE(plausible_rate(analyse_stream(frames)));
    // All in a tenth of a second: played out of a buffer, not streamed.
    for (std::size_t i = 0; i < frames.size(); ++i) {
        frames[i].arrival_s = 0.1 * static_cast<double>(i) / 30.0;
    }
    EXPECT_GT(analyse_stream(frames).host_rate_hz, 200.0);
    EXPECT_FALSE(plausible_rate(analyse_stream(frames)));
    // Timestamps 66.7 ms apart (every other period lost) read at 15/s.
    for (std::uint32_t i = 0; i < frames.size(); ++i) {
        frames[i].ticks = i * 50000 / 3;
        frames[i].arrival_s = i / 15.0;
    }
    EXPECT_NEAR(analyse_stream(frames).frame_rate_hz, 15.0, 0.01);
    EXPECT_EQ(analyse_stream(frames).lost_frames, 30U);
    EXPECT_FALSE(plausible_rate(analyse_stream(frames)));
}

TEST(ProbeAnalysisTest, SampleOrderIsTheOneCloserToOneG) {
    ProbeCalibration k16{{0, 0, 0}, {0x3F00, 0x3F00, 0x3F00}};
    std::vector<ProbeFrame> msb{frame(0, 0, {0, 0, 0x3F00})};
    const ByteOrderVerdict a = judge_sample_order(msb, k16);
    EXPECT_NEAR(a.msb_first_g, 1.0, 1e-9);
    EXPECT_TRUE(a.msb_first());
    std::vector<ProbeFrame> lsb{frame(0, 0, {0, 0, 0x003F})};  // 0x3F00 sent low byte first
    const ByteOrderVerdict b = judge_sample_order(lsb, k16);
    EXPECT_NEAR(b.lsb_first_g, 1.0, 1e-9);
    EXPECT_FALSE(b.msb_first());
}

TEST(ProbeAnalysisTest, ButtonBitFinderNeedsPressAndRelease) {
    ButtonBitFinder finder(0x01);  // bit 0 is set all the time: never a button
    EXPECT_FALSE(finder.feed(0x01));
    EXPECT_FALSE(finder.feed(0x11));  // bit 4 pressed
    EXPECT_FALSE(finder.feed(0x11));
    EXPECT_EQ(finder.feed(0x01), 4U);  // and released
    finder.next(4);
    EXPECT_FALSE(finder.feed(0x11));  // bit 4 again: already button 1, ignored
    EXPECT_FALSE(finder.feed(0x01));
    EXPECT_FALSE(finder.feed(0x41));
    EXPECT_EQ(finder.feed(0x01), 6U);
}

TEST(ProbeAnalysisTest, StillNoiseInCountsAndMetresPerSecondSquared) {
    ProbeCalibration k{{0, 0, 0}, {63, 63, 63}};
    std::vector<ProbeFrame> frames{frame(0, 0, {1, 0, 63}), frame(1, 0, {-1, 0, 63})};
    const StillStats st = analyse_still(frames, 0, k);
    EXPECT_EQ(st.samples, 8U);
    EXPECT_NEAR(st.sd_counts[0], 1.0, 1e-12);
    EXPECT_NEAR(st.sd_ms2[0], 9.80665 / 63.0, 1e-12);
    EXPECT_DOUBLE_EQ(st.sd_counts[2], 0.0);
    EXPECT_NEAR(st.mean_g, std::sqrt(1.0 + 63.0 * 63.0) / 63.0, 1e-12);
    EXPECT_TRUE(k.plausible());
    EXPECT_FALSE((ProbeCalibration{{0, 0, 0}, {0, 63, 63}}).plausible());
}

TEST(ProbeAnalysisTest, ConfigHoldsOnlyChangedKeysEachWithWhy) {
    ProbeFindings f;
    EXPECT_NE(probe_config_text(f).find("needs no configuration"), std::string::npos);
    EXPECT_EQ(probe_config_text(f).find('['), std::string::npos);
    f.usb_product_id = 0x0120;  // the default: no key
    f.mask_msb_first = false;
    f.mask_why = "measured mask";
    f.button_bits = {4, 6, 2};
    f.buttons_why = "measured buttons";
    f.sample_msb_first = true;  // measured, and the default
    const std::string text = probe_config_text(f);
    EXPECT_NE(text.find("[receiver]\n# measured mask\nmask_msb_first = false\n"), std::string::npos)
        << text;
    EXPECT_NE(text.find("# measured buttons\nbutton_bits = 4 6 2\n"), std::string::npos) << text;
    EXPECT_EQ(text.find("[daemon]"), std::string::npos) << text;
    EXPECT_EQ(text.find("sample_msb_first"), std::string::npos) << text;
    f.usb_product_id = 0x0777;
    f.pid_why = "enumerates as 15a2:0777";
    EXPECT_NE(probe_config_text(f).find(
                  "[daemon]\n# enumerates as 15a2:0777\nusb_product_ids = 0x0777\n"),
              std::string::npos);
}

}  // namespace
}  // namespace zstar::ctl
