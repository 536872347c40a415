// The programs' small-file reader and writer (zstar/text_file.hpp): configuration and
// calibration files are read through it, so a device node, a FIFO or a huge file named by
// mistake is refused before any read (loading can neither block nor fill memory).
#include "zstar/text_file.hpp"

#include <fstream>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include "zstar/core/calibration.hpp"

#include "config.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

std::string read_error(const std::string& path, std::uintmax_t max_bytes = 64 * 1024) {
    try {
        static_cast<void>(read_text_file(path, max_bytes, "calibration file"));
    } catch (const std::runtime_error& e) {
        return e.what();
    }
    return "";
}

TEST(TextFileTest, WriteThenReadGivesTheTextBack) {
    test::TempDir dir;
    const std::string path = dir.file("x.cal");
    write_text_file(path, "bias = 0 0 0\n");
    EXPECT_EQ(read_text_file(path, 1024, "calibration file"), "bias = 0 0 0\n");
    write_text_file(path, "shorter\n");  // replaced, not appended
    EXPECT_EQ(read_text_file(path, 1024, "calibration file"), "shorter\n");
}

TEST(TextFileTest, DeviceNodesHugeAndMissingFilesAreRefusedNamingTheFile) {
    for (const char* node : {"/dev/zero", "/dev/null"}) {
        EXPECT_EQ(read_error(node), std::string(node) + ": not a regular file");
    }
    test::TempDir dir;
    const std::string huge = dir.file("huge.cal");
    std::ofstream(huge) << "bias = 0 0 0\n" << std::string(70 * 1024, '#') << "\n";
    EXPECT_NE(read_error(huge).find(huge + ": "), std::string::npos);
    EXPECT_NE(read_error(huge).find("too large for a calibration file (at most 64 KiB)"),
              std::string::npos)
        << read_error(huge);
    const std::string missing = dir.file("nope.cal");
    EXPECT_EQ(read_error(missing),
              missing + ": cannot open calibration file: No such file or directory");
    EXPECT_THROW(write_text_file(dir.file("no_such_dir/x.cal"), "x"), std::runtime_error);
}

// The daemon reads a calibration named in its configuration through it: the error names the
// configuration line and the calibration file.
TEST(TextFileTest, ACalibrationKeyNamingADeviceIsAConfigurationError) {
    const auto file = daemon::ConfigFile::parse("[pipeline]\ncalibration = /dev/zero\n", "z.conf");
    core::PipelineConfig c;
    try {
        daemon::apply_pipeline_config(file, c);
        FAIL() << "no error";
    } catch (const daemon::ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("z.conf:2: pipeline.calibration: /dev/zero: not a "
                                             "regular file"),
                  std::string::npos)
            << e.what();
    }
}

}  // namespace
}  // namespace zstar
