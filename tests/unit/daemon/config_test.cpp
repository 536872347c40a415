// Configuration parsing: sections, comments, every pipeline key, and errors that name the line.
#include "config.hpp"

#include <fstream>

#include <gtest/gtest.h>

#include "zstar/core/calibration.hpp"
#include "zstar/text_file.hpp"

#include "service.hpp"
#include "test_util.hpp"

namespace zstar::daemon {
namespace {

TEST(ConfigTest, ParsesSectionsAndComments) {
    const auto f = ConfigFile::parse(
        "# top\n[pipeline]\nmethod = thesis  # inline\n\n[daemon]\ndevice=/dev/x\n", "t.ini");
    ASSERT_EQ(f.entries.size(), 2U);
    EXPECT_EQ(f.entries.at("pipeline.method").value, "thesis");
    EXPECT_EQ(f.entries.at("pipeline.method").line, 3);
    EXPECT_EQ(f.entries.at("daemon.device").value, "/dev/x");
}

TEST(ConfigTest, AppliesPipelineKeys) {
    const auto f = ConfigFile::parse(
        "[pipeline]\nmethod = thesis\nbutton = 2\ndebounce_samples = 0\npost_rest_s = 0.8\n"
        "[default]\nmargin_s = 0.2\nprogress_interpolation = false\nintegrator = simpson38\n"
        "ref_search_s = 1.5\nrest_weight_power = 0.25\n"
        "[thesis]\nintegrator = trapezoid\n[daemon]\nanything = goes\n",
        "t.ini");
    core::PipelineConfig c;
    apply_pipeline_config(f, c);
    EXPECT_EQ(c.method, core::Method::Thesis);
    EXPECT_EQ(c.button_mask, 0x02);
    EXPECT_EQ(c.debounce_samples, 0U);
    EXPECT_DOUBLE_EQ(c.post_rest_s, 0.8);
    EXPECT_DOUBLE_EQ(c.default_method.margin_s, 0.2);
    EXPECT_DOUBLE_EQ(c.default_method.ref_search_s, 1.5);
    EXPECT_DOUBLE_EQ(c.default_method.rest_weight_power, 0.25);
    EXPECT_FALSE(c.default_method.progress_interpolation);
    EXPECT_EQ(c.default_method.integrator, core::IntegratorKind::Simpson38);
    EXPECT_EQ(c.thesis.integrator, core::IntegratorKind::Trapezoid);
}

void expect_error(const std::string& text, const std::string& fragment) {
    core::PipelineConfig c;
    try {
        apply_pipeline_config(ConfigFile::parse(text, "bad.ini"), c);
        FAIL() << "no error for: " << text;
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
}

TEST(ConfigTest, AppliesSelfCalibrationKeys) {
    core::PipelineConfig c;
    EXPECT_EQ(c.self_calibration.mode, core::SelfCalibrationMode::Apply);  // the default
    apply_pipeline_config(
        ConfigFile::parse("[calibration]\nself_calibration = report\nself_min_rests = 20\n"
                          "self_rests_kept = 100\nself_min_spread_deg = 45\nself_min_gain = 0.5\n",
                          "s.conf"),
        c);
    EXPECT_EQ(c.self_calibration.mode, core::SelfCalibrationMode::Report);
    EXPECT_EQ(c.self_calibration.min_rests, 20U);
    EXPECT_EQ(c.self_calibration.capacity, 100U);
    EXPECT_DOUBLE_EQ(c.self_calibration.min_spread_deg, 45.0);
    EXPECT_DOUBLE_EQ(c.self_calibration.min_gain, 0.5);
    apply_pipeline_config(ConfigFile::parse("[calibration]\nself_calibration = off\n", "s.conf"),
                          c);
    EXPECT_EQ(c.self_calibration.mode, core::SelfCalibrationMode::Off);
    expect_error("[calibration]\nself_calibration = always\n", "not one of off, report, apply");
    expect_error("[calibration]\nself_min_rests = 2\n", "must be between 3 and 128");
    expect_error("[calibration]\nself_colour = red\n", "calibration.self_colour: unknown key");
    expect_error("[calibration]\nself_min_rests = 40\nself_rests_kept = 30\n",
                 "bad.ini:3: calibration.self_min_rests = 40 (line 2), calibration.self_rests_kept "
                 "= 30 (line 3): the rests a fit needs must not exceed the rests kept");
}

TEST(ConfigTest, ErrorsNameTheFileLineAndKey) {
    expect_error("[pipeline]\nmethd = x\n", "bad.ini:2: pipeline.methd: unknown key");
    expect_error("[pipeline]\nmethod = best\n", "not default or thesis");
    expect_error("[pipeline]\nbutton = 4\n", "must be 1, 2 or 3");
    expect_error("[pipeline]\npost_rest_s = soon\n", "is not a number");
    expect_error("[default]\nscale_trim = maybe\n", "not a boolean");
    expect_error("[pipeline]\nmax_stroke_s = 59\nhistory_samples = 300\n", "history_samples");
    expect_error("[pipeline]\nhistory_samples = 1048576\n", "must be between 256 and 65536");
    EXPECT_THROW(ConfigFile::parse("[pipeline\n", "x"), ConfigError);
    EXPECT_THROW(ConfigFile::parse("novalue\n", "x"), ConfigError);
    EXPECT_THROW(ConfigFile::parse("a=1\na=2\n", "x"), ConfigError);
    EXPECT_THROW(ConfigFile::load("/nonexistent/zstard.conf"), ConfigError);
}

// A device node or an oversized file named by mistake is refused before any read, so loading
// can neither block nor fill memory.
TEST(ConfigTest, DeviceNodesAndHugeFilesAreRefused) {
    const auto message = [](const std::string& path) {
        try {
            static_cast<void>(ConfigFile::load(path));
        } catch (const ConfigError& e) {
            return std::string(e.what());
        }
        return std::string("(no error)");
    };
    EXPECT_NE(message("/dev/zero").find("/dev/zero: not a regular file"), std::string::npos);
    test::TempDir dir;
    const std::string huge = dir.file("huge.conf");
    {
        std::ofstream out(huge);
        out << "[daemon]\n" << std::string(1100 * 1024, '#') << "\n";
    }
    EXPECT_NE(message(huge).find("too large for a configuration file"), std::string::npos)
        << message(huge);
}

TEST(ConfigTest, LoadsCalibrationFiles) {
    test::TempDir dir;
    core::SensorCalibration cal;
    cal.bias_g = Eigen::Vector3d(0.01, -0.02, 0.03);
    cal.matrix(0, 1) = 0.01;
    write_text_file(dir.file("cal.txt"), core::format_calibration(cal));
    const auto f = ConfigFile::parse("[pipeline]\ncalibration = " + dir.file("cal.txt") +
                                         "\ncalibration.sensor3 = " + dir.file("cal.txt") + "\n",
                                     "t.ini");
    core::PipelineConfig c;
    apply_pipeline_config(f, c);
    EXPECT_DOUBLE_EQ(c.calibration.bias_g.y(), -0.02);
    EXPECT_TRUE(c.has_sensor_calibration[3]);
    EXPECT_DOUBLE_EQ(c.per_sensor_calibration[3].matrix(0, 1), 0.01);
    expect_error("[pipeline]\ncalibration = /nonexistent.cal\n", "pipeline.calibration");
}

TEST(ConfigTest, TheSelfCalibrationFileLivesNextToTheCalibrationAndNeverIsIt) {
    test::TempDir dir;
    const std::string cal = dir.file("sensor0.cal");
    write_text_file(cal, core::format_calibration(core::SensorCalibration{}));
    const auto options = [](const std::string& text) {
        ServiceOptions o;
        std::string level;
        apply_daemon_config(ConfigFile::parse(text, "s.conf"), o, level);
        return o;
    };
    EXPECT_EQ(options("[pipeline]\ncalibration = " + cal + "\n").self_calibration_file,
              cal + ".self");
    EXPECT_EQ(options("[daemon]\n").self_calibration_file, "");
    EXPECT_FALSE(options("[daemon]\n").self_calibration_file_set);
    const auto named = options("[calibration]\nself_calibration_file = /var/lib/x/self\n");
    EXPECT_EQ(named.self_calibration_file, "/var/lib/x/self");
    EXPECT_TRUE(named.self_calibration_file_set);
    const auto none = options("[pipeline]\ncalibration = " + cal +
                              "\n[calibration]\nself_calibration_file = none\n");
    EXPECT_EQ(none.self_calibration_file, "");
    EXPECT_TRUE(none.self_calibration_file_set);
    // zstar-replay's side of the same file accepts the key.
    core::PipelineConfig c;
    EXPECT_NO_THROW(apply_pipeline_config(
        ConfigFile::parse("[calibration]\nself_calibration_file = /x\n", "s.conf"), c));
    try {
        static_cast<void>(options("[pipeline]\ncalibration.sensor2 = " + cal +
                                  "\n[calibration]\nself_calibration_file = " + dir.file(".") +
                                  "/sensor0.cal\n"));
        ADD_FAILURE() << "no error";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find(
                      "s.conf:4: calibration.self_calibration_file: is the calibration file of "
                      "pipeline.calibration.sensor2: zstard never writes a calibration file"),
                  std::string::npos)
            << e.what();
    }
}

TEST(ConfigTest, AppliesDaemonAndReceiverKeys) {
    const auto f = ConfigFile::parse(
        "[daemon]\ndevice = /dev/zstar3\nsocket = /tmp/z.sock\nlog_level = debug\nmax_clients = "
        "10\n"
        "usb_product_ids = 0x0120, 0x0038\nidle_timeout_s = 60\n"
        "[receiver]\nmode16 = true\nindex_encoding = ascii\nbutton_bits = 2 1 0\nreply_timeout_ms "
        "= 500\n"
        "backoff_max_ms = 1000\ndefault_counts_per_g = 64\n[pipeline]\nmethod = thesis\n",
        "d.ini");
    ServiceOptions o;
    std::string level;
    apply_daemon_config(f, o, level);
    EXPECT_EQ(o.device, "/dev/zstar3");
    EXPECT_EQ(o.clients.socket_path, "/tmp/z.sock");
    EXPECT_EQ(level, "debug");
    EXPECT_EQ(o.clients.max_clients, 10U);
    EXPECT_EQ(o.usb_product_ids, (std::vector<std::uint16_t>{0x0120, 0x0038}));
    EXPECT_EQ(o.clients.idle_timeout, std::chrono::seconds(60));
    EXPECT_TRUE(o.receiver.protocol.mode16);
    EXPECT_EQ(o.receiver.protocol.index_encoding, driver::IndexEncoding::Ascii);
    EXPECT_EQ(o.receiver.protocol.button_bits, (std::array<std::uint8_t, 3>{2, 1, 0}));
    EXPECT_EQ(o.receiver.protocol.reply_timeout, std::chrono::milliseconds(500));
    EXPECT_EQ(o.receiver.backoff_max, std::chrono::milliseconds(1000));
    EXPECT_DOUBLE_EQ(o.receiver.protocol.default_counts_per_g, 64.0);
    auto bad = [](const std::string& text, const std::string& fragment) {
        ServiceOptions opts;
        std::string lvl;
        try {
            apply_daemon_config(ConfigFile::parse(text, "d.ini"), opts, lvl);
            ADD_FAILURE() << "no error for " << text;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
        }
    };
    bad("[daemon]\nsockt = x\n", "d.ini:2: daemon.sockt: unknown key");
    bad("[daemon]\nusb_product_ids = 0x10000\n", "not a USB product ID");
    bad("[receiver]\nbutton_bits = 1 2\n", "three bit numbers");
    bad("[receiver]\nindex_encoding = hex\n", "raw or ascii");
    bad("[daemon]\nmax_clients = 0\n", "between 1 and 65536");
}

TEST(ConfigTest, KeysOutsideAKnownSectionAreErrors) {
    auto expect_parse_error = [](const std::string& text, const std::string& fragment) {
        try {
            static_cast<void>(ConfigFile::parse(text, "s.ini"));
            ADD_FAILURE() << "no error for " << text;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
        }
    };
    expect_parse_error("# zstard\ndevice = /dev/zstar3\n",
                       "s.ini:2: 'device' comes before any [section] header");
    expect_parse_error("[daemon]\ndevice = x\n[Daemon]\n",
                       "s.ini:3: unknown section [Daemon] (known: daemon, receiver, igtl, "
                       "pipeline, default, thesis, calibration)");
    for (const char* section :
         {"daemon", "receiver", "igtl", "pipeline", "default", "thesis", "calibration"}) {
        EXPECT_NO_THROW(
            static_cast<void>(ConfigFile::parse(std::string("[") + section + "]\n", "s.ini")));
    }
}

TEST(ConfigTest, AppliesOpenIgtlinkKeysAndChecksDeviceNames) {
    const auto f = ConfigFile::parse(
        "[igtl]\nport = 18944\nbind = 0.0.0.0\ndevice_name = Stylus{sensor}\n"
        "stroke_name = Stylus{sensor}Result\nrate = 30\nmax_clients = 8\n"
        "max_requests_per_s = 50\nqueue_bytes = 65536\n",
        "i.ini");
    ServiceOptions o;
    std::string level;
    EXPECT_FALSE(IgtlServer::enabled(o.igtl));  // off by default
    apply_daemon_config(f, o, level);
    EXPECT_TRUE(IgtlServer::enabled(o.igtl));
    EXPECT_EQ(o.igtl.port, 18944);
    EXPECT_EQ(o.igtl.bind_address, "0.0.0.0");
    EXPECT_EQ(o.igtl_output.tool_name, "Stylus{sensor}");
    EXPECT_EQ(igtl::expand_device_name(o.igtl_output.tool_name, 12), "Stylus12");
    EXPECT_EQ(igtl::expand_device_name(o.igtl_output.stroke_name, 3), "Stylus3Result");
    EXPECT_DOUBLE_EQ(o.igtl_output.rate_hz, 30.0);
    EXPECT_EQ(o.igtl.max_clients, 8U);
    EXPECT_DOUBLE_EQ(o.igtl.max_requests_per_s, 50.0);
    EXPECT_EQ(o.igtl.max_queue_bytes, 65536U);
    auto bad = [](const std::string& text, const std::string& fragment) {
        ServiceOptions opts;
        std::string lvl;
        try {
            apply_daemon_config(ConfigFile::parse(text, "i.ini"), opts, lvl);
            ADD_FAILURE() << "no error for " << text;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
        }
    };
    bad("[igtl]\nport = 70000\n", "i.ini:2: igtl.port: must be between 0 and 65535");
    bad("[igtl]\nprot = 1\n", "igtl.prot: unknown key");
    // 21 characters once expanded for sensor 15: too long for the header's field.
    bad("[igtl]\ndevice_name = AVeryLongPointer{sensor}XYZ\n", "i.ini:2: igtl.device_name");
    bad("[igtl]\nstroke_name = Pen Stroke\n", "1-20 printable ASCII characters");
    bad("[igtl]\nrate = -1\n", "igtl.rate");
}

// The bounds on what one client may make the daemon hold or do (issue 9, defect 1).
TEST(ConfigTest, AppliesClientBoundsAndRequestRate) {
    const auto f = ConfigFile::parse(
        "[daemon]\nclient_queue_messages = 512\nclient_reply_bytes = 16384\nclient_replies = 8\n"
        "max_requests_per_s = 2.5\nrequest_burst = 5\n",
        "c.ini");
    ServiceOptions o;
    std::string level;
    apply_daemon_config(f, o, level);
    EXPECT_EQ(o.clients.max_queue_messages, 512U);
    EXPECT_EQ(o.clients.max_reply_bytes, 16384U);
    EXPECT_EQ(o.clients.max_replies, 8U);
    EXPECT_DOUBLE_EQ(o.clients.max_requests_per_s, 2.5);
    EXPECT_DOUBLE_EQ(o.clients.request_burst, 5.0);
    for (const char* text : {"[daemon]\nclient_replies = 0\n",
                             "[daemon]\nclient_reply_bytes = 10\n",
                             "[daemon]\nmax_requests_per_s = 0\n",
                             "[daemon]\nrequest_burst = 0.5\n"}) {
        ServiceOptions opts;
        EXPECT_THROW(apply_daemon_config(ConfigFile::parse(text, "c.ini"), opts, level),
                     ConfigError)
            << text;
    }
}

// Rules between keys name every key of the rule with its line (or "default"), anchored at the
// last line that sets one of them (issue 9, defect 6).
TEST(ConfigTest, CrossKeyErrorsNameEveryKeyAndLine) {
    const auto message = [](const std::string& text) -> std::string {
        const auto file = ConfigFile::parse(text, "x.conf");
        try {
            core::PipelineConfig c;
            apply_pipeline_config(file, c);
            ServiceOptions o;
            std::string level;
            apply_daemon_config(file, o, level);
        } catch (const ConfigError& e) {
            return e.what();
        }
        return "no error";
    };
    EXPECT_EQ(message("[pipeline]\nsample_rate_hz = 100\n# c\nfir_cutoff_hz = 55\n"),
              "x.conf:4: pipeline.fir_cutoff_hz = 55 (line 4), pipeline.sample_rate_hz = 100 "
              "(line 2): the filter cut-off must lie below half the sample rate (50 Hz)");
    EXPECT_EQ(message("[pipeline]\nfir_cutoff_hz = 61\n"),
              "x.conf:2: pipeline.fir_cutoff_hz = 61 (line 2), pipeline.sample_rate_hz = default: "
              "the filter cut-off must lie below half the sample rate (60 Hz)");
    const std::string history =
        message("[pipeline]\nhistory_samples = 1000\n\n\nmax_stroke_s = 9\n");
    EXPECT_EQ(history.rfind("x.conf:5: pipeline.history_samples = 1000 (line 2), "
                            "pipeline.pre_rest_max_s = default, pipeline.max_stroke_s = 9 (line "
                            "5), pipeline.post_rest_s = default, pipeline.sample_rate_hz = default",
                            0),
              0U)
        << history;
    EXPECT_NE(history.find("at least 1348 samples"), std::string::npos) << history;  // 11.1 s
    EXPECT_NE(message("[default]\nref_slice_near_s = 0.5\nref_slice_far_s = 0.3\n")
                  .find("x.conf:3: default.ref_slice_far_s = 0.3 (line 3), "
                        "default.ref_slice_near_s = 0.5 (line 2)"),
              std::string::npos);
    EXPECT_NE(message("[daemon]\nclient_queue_bytes = 8192\nclient_soft_queue_bytes = 16384\n")
                  .find("x.conf:3: daemon.client_soft_queue_bytes = 16384 (line 3), "
                        "daemon.client_queue_bytes = 8192 (line 2)"),
              std::string::npos);
    EXPECT_NE(message("[receiver]\nbackoff_initial_ms = 5000\n")
                  .find("x.conf:2: receiver.backoff_initial_ms = 5000 (line 2), "
                        "receiver.backoff_max_ms = default: the first reopen delay"),
              std::string::npos);
    // Within the rules: accepted.
    EXPECT_EQ(message("[pipeline]\nsample_rate_hz = 100\nfir_cutoff_hz = 49\n[receiver]\n"
                      "backoff_initial_ms = 100\nbackoff_max_ms = 100\n"),
              "no error");
}

// The filters follow the pipeline's sample rate: a FirConfig left at 120 Hz would put the
// cut-off elsewhere on a stick configured for another rate.
TEST(ConfigTest, FiltersAreDesignedAtThePipelineRate) {
    core::PipelineConfig c;
    apply_pipeline_config(ConfigFile::parse("[pipeline]\nsample_rate_hz = 50\n", "r.conf"), c);
    const core::Pipeline pipeline(c);
    EXPECT_DOUBLE_EQ(pipeline.config().fir.sample_rate_hz, 50.0);
    EXPECT_DOUBLE_EQ(pipeline.config().default_method.fir.sample_rate_hz, 50.0);
}

}  // namespace
}  // namespace zstar::daemon
