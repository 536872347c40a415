// Recording faults, on real files: no clobbering (existing files, symbolic links, missing
// directories), the 0.5 s flush bound (writer age check, Receiver's timer), a full disk
// (RLIMIT_FSIZE in a forked child) ending the file at a record boundary while streaming goes on,
// SIGHUP's reopen, and readers keeping the complete records of a file whose last one is cut.
#include <algorithm>
#include <array>
#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <spdlog/logger.h>
#include <spdlog/sinks/ostream_sink.h>

#include "zstar/driver/capture.hpp"
#include "zstar/driver/error.hpp"
#include "zstar/driver/receiver.hpp"

#include "asio_util.hpp"
#include "frames.hpp"
#include "scripted_byte_stream.hpp"
#include "test_util.hpp"

namespace zstar::driver::capture_faults_test {
namespace {

using namespace std::chrono_literals;
using std::chrono::nanoseconds;
namespace fs = std::filesystem;

constexpr std::size_t kRecordHeader = 13;

std::vector<std::byte> to_bytes(std::string_view s) {
    std::vector<std::byte> out(s.size());
    std::transform(s.begin(), s.end(), out.begin(), [](char c) {
        return static_cast<std::byte>(static_cast<unsigned char>(c));
    });
    return out;
}

std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void spit(const std::string& path, std::string_view text) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
}

std::uintmax_t size_of(const std::string& path) {
    std::error_code ec;
    const auto n = fs::file_size(path, ec);
    return ec ? 0 : n;
}

/// All FromDevice bytes of the capture at `path` as it is on disk now (0 if unreadable).
std::size_t device_bytes_on_disk(const std::string& path) {
    try {
        return Capture::load(path).device_bytes().size();
    } catch (const std::exception&) {
        return 0;
    }
}

// --- Opening: never over anything that exists ----------------------------------------------

TEST(CaptureOpenTest, AnExistingFileIsNeverModifiedAndTheNextNameIsUsed) {
    test::TempDir dir;
    const std::string path = dir.file("rec.cap");
    spit(path, "precious crash recording");
    const auto before = fs::last_write_time(path);

    CaptureWriter w;
    const CaptureFileChoice choice = w.open(path, {{"k", "v"}});
    EXPECT_EQ(choice.requested, path);
    EXPECT_EQ(choice.path, dir.file("rec.1.cap"));
    EXPECT_EQ(w.path(), dir.file("rec.1.cap"));
    EXPECT_EQ(choice.skipped, std::vector<std::string>{path});
    EXPECT_TRUE(choice.skipped_symlinks.empty());
    std::error_code ec;
    w.append(Direction::FromDevice, nanoseconds{1}, to_bytes("abc"), ec);
    ASSERT_FALSE(ec);
    w.close();

    // A second recording (a restart after a crash) takes the next free name again.
    CaptureWriter w2;
    EXPECT_EQ(w2.open(path, {}).path, dir.file("rec.2.cap"));
    w2.close();

    EXPECT_EQ(slurp(path), "precious crash recording");
    EXPECT_EQ(fs::last_write_time(path), before);
    const Capture c = Capture::load(dir.file("rec.1.cap"), TailPolicy::Strict);
    ASSERT_EQ(c.records.size(), 1U);
    EXPECT_EQ(c.records[0].bytes, to_bytes("abc"));
}

TEST(CaptureOpenTest, ASymbolicLinkIsNeverFollowed) {
    test::TempDir dir;
    const std::string target = dir.file("target.txt");
    spit(target, "not yours");
    const std::string link = dir.file("rec.cap");
    fs::create_symlink(target, link);
    const std::string dangling = dir.file("dangling.cap");
    const std::string nowhere = dir.file("nowhere");
    fs::create_symlink(nowhere, dangling);

    CaptureWriter w;
    const CaptureFileChoice choice = w.open(link, {});
    EXPECT_EQ(choice.path, dir.file("rec.1.cap"));
    EXPECT_EQ(choice.skipped_symlinks, std::vector<std::string>{link});
    w.close();
    EXPECT_EQ(slurp(target), "not yours");
    EXPECT_TRUE(fs::is_symlink(fs::symlink_status(link)));
    EXPECT_FALSE(fs::is_symlink(fs::symlink_status(choice.path)));

    // A dangling link would make a following open() create its target: not here.
    CaptureWriter w2;
    EXPECT_EQ(w2.open(dangling, {}).path, dir.file("dangling.1.cap"));
    EXPECT_FALSE(fs::exists(fs::symlink_status(nowhere)));
}

TEST(CaptureOpenTest, TheCounterGoesBeforeTheExtension) {
    test::TempDir dir;
    fs::create_directories(dir.file("d.x"));
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"noext", "noext.1"},
        {".hidden", ".hidden.1"},
        {"a.tar.gz", "a.tar.1.gz"},
        {"d.x/rec", "d.x/rec.1"},  // a dot in a directory name is not an extension
    };
    for (const auto& [name, next] : cases) {
        SCOPED_TRACE(name);
        spit(dir.file(name), "old");
        CaptureWriter w;
        EXPECT_EQ(w.open(dir.file(name), {}).path, dir.file(next));
        EXPECT_EQ(slurp(dir.file(name)), "old");
    }
}

TEST(CaptureOpenTest, GivesUpAfterTheLastCounterAndTakesTheFirstFreeName) {
    test::TempDir dir;
    const std::string path = dir.file("rec.cap");
    spit(path, "0");
    for (unsigned n = 1; n <= CaptureWriter::kMaxNameCounter; ++n) {
        spit(dir.file("rec." + std::to_string(n) + ".cap"), std::to_string(n));
    }
    CaptureWriter w;
    try {
        w.open(path, {});
        FAIL() << "open succeeded with every name taken";
    } catch (const std::system_error& e) {
        EXPECT_EQ(e.code(), std::errc::file_exists);
        EXPECT_NE(std::string(e.what()).find("rec.999.cap"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(w.is_open());
    fs::remove(dir.file("rec.500.cap"));
    EXPECT_EQ(w.open(path, {}).path, dir.file("rec.500.cap"));
    EXPECT_EQ(slurp(dir.file("rec.499.cap")), "499");
}

TEST(CaptureOpenTest, AMissingDirectoryIsAClearError) {
    test::TempDir dir;
    const std::string path = dir.file("missing/rec.cap");
    CaptureWriter w;
    try {
        w.open(path, {});
        FAIL() << "open succeeded";
    } catch (const std::system_error& e) {
        EXPECT_EQ(e.code(), std::errc::no_such_file_or_directory);
        EXPECT_NE(
            std::string(e.what()).find("directory " + dir.file("missing") + " does not exist"),
            std::string::npos)
            << e.what();
    }
    EXPECT_FALSE(fs::exists(dir.file("missing")));

    spit(dir.file("plain"), "x");  // a file where a directory should be
    try {
        w.open(dir.file("plain/rec.cap"), {});
        FAIL() << "open succeeded";
    } catch (const std::system_error& e) {
        EXPECT_EQ(e.code(), std::errc::not_a_directory);
        EXPECT_NE(std::string(e.what()).find("not a directory"), std::string::npos) << e.what();
    }
    EXPECT_EQ(slurp(dir.file("plain")), "x");
}

TEST(CaptureOpenTest, NewFilesAreMode0640BeforeTheUmask) {
    test::TempDir dir;
    const ::mode_t old_umask = ::umask(0);
    CaptureWriter w;
    w.open(dir.file("m.cap"), {});
    ::umask(old_umask);
    struct stat st {};
    ASSERT_EQ(::stat(dir.file("m.cap").c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777U, 0640U);
}

// --- Flushing: at most 0.5 s in memory -----------------------------------------------------

TEST(CaptureFlushTest, AppendWritesOutBytesOlderThanHalfASecond) {
    test::TempDir dir;
    const std::string path = dir.file("age.cap");
    CaptureWriter w;
    w.open(path, {});
    const std::uintmax_t header = size_of(path);
    ASSERT_EQ(header, w.bytes_written());
    std::error_code ec;
    const auto t0 = std::chrono::steady_clock::now();
    w.append(Direction::FromDevice, nanoseconds{0}, to_bytes("first"), ec);
    ASSERT_FALSE(ec);
    EXPECT_TRUE(w.dirty());
    std::this_thread::sleep_for(200ms);
    w.append(Direction::FromDevice, nanoseconds{1}, to_bytes("second"), ec);
    ASSERT_FALSE(ec);
    if (std::chrono::steady_clock::now() - t0 < 450ms) {
        EXPECT_EQ(size_of(path), header) << "young bytes are buffered";
    }
    std::this_thread::sleep_for(350ms);  // "first" is now older than 0.5 s
    w.append(Direction::FromDevice, nanoseconds{2}, to_bytes("third"), ec);
    ASSERT_FALSE(ec);
    // No flush(), no close(): the age check of this append wrote everything out.
    EXPECT_FALSE(w.dirty());
    const Capture c = Capture::load(path, TailPolicy::Strict);
    ASSERT_EQ(c.records.size(), 3U);
    EXPECT_EQ(c.records[0].bytes, to_bytes("first"));
    EXPECT_EQ(size_of(path), w.bytes_written());
}

TEST(CaptureFlushTest, AFullBufferIsWrittenOutAtOnce) {
    test::TempDir dir;
    const std::string path = dir.file("big.cap");
    CaptureWriter w;
    w.open(path, {});
    const std::vector<std::byte> chunk(4096, std::byte{'x'});
    std::error_code ec;
    for (int i = 0; i < 20; ++i) {
        w.append(Direction::FromDevice, nanoseconds{i}, chunk, ec);
        ASSERT_FALSE(ec);
    }
    EXPECT_GT(size_of(path), CaptureWriter::kFlushBytes / 2);
    EXPECT_LE(w.bytes_buffered(), CaptureWriter::kFlushBytes);
    // Whatever got out is whole records.
    EXPECT_FALSE(Capture::load(path).truncated_tail);
}

TEST(CaptureFlushTest, CloseDestructionAndMoveKeepEveryRecord) {
    test::TempDir dir;
    std::error_code ec;
    {
        CaptureWriter a;
        a.open(dir.file("m.cap"), {});
        a.append(Direction::ToDevice, nanoseconds{0}, to_bytes("R"), ec);
        CaptureWriter b(std::move(a));
        EXPECT_FALSE(a.is_open());  // NOLINT(bugprone-use-after-move): moved-from is closed
        b.append(Direction::FromDevice, nanoseconds{1}, to_bytes("N"), ec);
        CaptureWriter c;
        c = std::move(b);
        c.append(Direction::FromDevice, nanoseconds{2}, to_bytes("n"), ec);
        ASSERT_FALSE(ec);
    }  // destructor flushes
    const Capture c = Capture::load(dir.file("m.cap"), TailPolicy::Strict);
    EXPECT_EQ(c.records.size(), 3U);
}

// --- A full disk: RLIMIT_FSIZE in a forked child -------------------------------------------

/// Runs `body` in a forked child with SIGXFSZ ignored and a file size limit; returns what it
/// returned (key=value lines), or "child failed ..." lines.
std::map<std::string, std::string> in_limited_child(rlim_t limit,
                                                    const std::function<std::string()>& body) {
    std::array<int, 2> fds{};
    if (::pipe(fds.data()) != 0) {
        ADD_FAILURE() << "pipe failed";
        return {};
    }
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::close(fds[0]);
        std::signal(SIGXFSZ, SIG_IGN);  // as zstard does: the write fails with EFBIG instead
        const struct rlimit lim { limit, limit };
        std::string out;
        if (::setrlimit(RLIMIT_FSIZE, &lim) != 0) {
            out = "error=setrlimit failed\n";
        } else {
            try {
                out = body();
            } catch (const std::exception& e) {
                out = std::string("error=") + e.what() + "\n";
            }
        }
        std::size_t done = 0;
        while (done < out.size()) {
            const ssize_t n = ::write(fds[1], out.data() + done, out.size() - done);
            if (n <= 0) {
                break;
            }
            done += static_cast<std::size_t>(n);
        }
        ::_exit(0);
    }
    ::close(fds[1]);
    std::string text;
    std::array<char, 4096> buf{};
    ssize_t n = 0;
    while ((n = ::read(fds[0], buf.data(), buf.size())) > 0) {
        text.append(buf.data(), static_cast<std::size_t>(n));
    }
    ::close(fds[0]);
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "child status " << status;
    std::map<std::string, std::string> kv;
    std::istringstream lines(text);
    std::string line;
    while (std::getline(lines, line)) {
        const auto eq = line.find('=');
        if (eq != std::string::npos) {
            kv[line.substr(0, eq)] += line.substr(eq + 1);
        }
    }
    EXPECT_EQ(kv.count("error"), 0U) << kv["error"];
    return kv;
}

TEST(CaptureFullDiskTest, AWriteErrorCutsTheFileBackToTheLastCompleteRecord) {
    test::TempDir dir;
    const std::string path = dir.file("full.cap");
    constexpr std::size_t kHeader = 16;
    constexpr std::size_t kRecord = kRecordHeader + 100;
    constexpr rlim_t kLimit = kHeader + 3 * kRecord + 50;  // inside the fourth record
    auto kv = in_limited_child(kLimit, [&] {
        CaptureWriter w;
        w.open(path, {});
        const std::vector<std::byte> payload(100, std::byte{'p'});
        std::error_code ec;
        for (int i = 0; i < 10; ++i) {
            w.append(Direction::FromDevice, nanoseconds{i}, payload, ec);
        }
        w.flush(ec);
        std::error_code after;
        w.append(Direction::FromDevice, nanoseconds{99}, payload, after);
        return "ec=" + std::to_string(ec.value()) + "\nfailed=" + std::to_string(w.failed()) +
               "\nopen=" + std::to_string(w.is_open()) + "\nfailure=" + w.failure() +
               "\nbytes=" + std::to_string(w.bytes_written()) +
               "\nafter=" + std::to_string(after.value()) + "\n";
    });
    EXPECT_EQ(kv["ec"], std::to_string(EFBIG));
    EXPECT_EQ(kv["failed"], "1");
    EXPECT_EQ(kv["open"], "0");
    EXPECT_EQ(kv["after"], std::to_string(EFBIG)) << "a failed writer keeps saying why";
    EXPECT_EQ(kv["bytes"], std::to_string(kHeader + 3 * kRecord));
    EXPECT_NE(kv["failure"].find("File too large"), std::string::npos) << kv["failure"];
    EXPECT_NE(kv["failure"].find("byte " + std::to_string(kHeader + 3 * kRecord)),
              std::string::npos)
        << kv["failure"];
    // The file ends exactly after the third record: a valid capture, nothing to forgive.
    EXPECT_EQ(size_of(path), kHeader + 3 * kRecord);
    const Capture c = Capture::load(path, TailPolicy::Strict);
    EXPECT_EQ(c.records.size(), 3U);
    EXPECT_FALSE(c.truncated_tail);
}

TEST(CaptureFullDiskTest, AHeaderThatDoesNotFitLeavesNoFile) {
    test::TempDir dir;
    const std::string path = dir.file("tiny.cap");
    auto kv = in_limited_child(10, [&] {
        CaptureWriter w;
        try {
            w.open(path, {{"tool", "test"}});
            return std::string("opened=1\n");
        } catch (const std::system_error& e) {
            return "opened=0\ncode=" + std::to_string(e.code().value()) + "\nwhat=" + e.what() +
                   "\n";
        }
    });
    EXPECT_EQ(kv["opened"], "0");
    EXPECT_EQ(kv["code"], std::to_string(EFBIG));
    EXPECT_NE(kv["what"].find("cannot write capture " + path), std::string::npos) << kv["what"];
    EXPECT_FALSE(fs::exists(path));
}

// --- Through the Receiver ------------------------------------------------------------------

struct SampleCounter final : ReceiverListener, SampleSink {
    std::size_t samples = 0;
    void on_state(LinkState, std::string_view) override {}
    void on_sensor(const SensorInfo&) override {}
    void on_sample(const Sample&) override { ++samples; }
    void on_gap(const Gap&) override {}
};

/// A Receiver on a scripted stick: 10 frames after the start-up, then quiet until push_frames.
class Harness {
public:
    explicit Harness(const std::string& record_path) {
        options.protocol.drain_after_stop = 5ms;
        options.backoff_initial = 20ms;
        options.backoff_max = 80ms;
        options.watch_path = false;
        options.record_path = record_path;
        logger = std::make_shared<spdlog::logger>(
            "test", std::make_shared<spdlog::sinks::ostream_sink_st>(log_text));
        logger->set_pattern("%l: %v");
        logger->set_level(spdlog::level::debug);
    }
    void make() {
        receiver = std::make_unique<Receiver>(io.get_executor(),
                                              std::make_unique<PathLocator>("/dev/null"),
                                              options,
                                              listener,
                                              listener,
                                              logger);
        receiver->set_stream_opener(
            [this](const std::string&, std::error_code&) -> std::unique_ptr<ByteStream> {
                auto stream = std::make_unique<test::ScriptedByteStream>(io.get_executor());
                stream->set_responder([this](std::span<const std::uint8_t> in) {
                    auto out = test::mini_stick(in);
                    if (std::find(in.begin(), in.end(), 'X') != in.end()) {
                        for (int k = 0; k < 10; ++k) {
                            append_frame(out);
                        }
                    }
                    return out;
                });
                current = stream.get();
                return stream;
            });
    }
    void push_frames(int n) {
        std::vector<std::uint8_t> out;
        for (int k = 0; k < n; ++k) {
            append_frame(out);
        }
        current->push(std::move(out));
    }
    bool run_until(const std::function<bool()>& predicate, std::chrono::milliseconds timeout) {
        return test::run_until(io, predicate, timeout);
    }
    [[nodiscard]] std::size_t count(std::string_view needle) const {
        const std::string text = log_text.str();
        std::size_t n = 0;
        for (std::size_t at = text.find(needle); at != std::string::npos;
             at = text.find(needle, at + 1)) {
            ++n;
        }
        return n;
    }

    boost::asio::io_context io;
    ReceiverOptions options;
    SampleCounter listener;
    std::ostringstream log_text;
    std::shared_ptr<spdlog::logger> logger;
    std::unique_ptr<Receiver> receiver;
    test::ScriptedByteStream* current = nullptr;

private:
    void append_frame(std::vector<std::uint8_t>& out) {
        const auto f = test::rest_frame(static_cast<std::uint32_t>(0x100000 + 8333 * frame_++));
        out.insert(out.end(), f.begin(), f.end());
    }
    int frame_ = 0;
};

TEST(ReceiverRecordingTest, TheTimerWritesBufferedBytesOutWhenTheDeviceGoesQuiet) {
    test::TempDir dir;
    Harness h(dir.file("quiet.cap"));
    h.make();
    h.receiver->start();
    ASSERT_TRUE(h.run_until([&] { return h.listener.samples >= 40; }, 3s));
    const auto t_last = std::chrono::steady_clock::now();  // the stick is quiet from here on
    const std::uint64_t rx = h.receiver->stats().bytes_read;
    ASSERT_GT(rx, 0U);
    // No flush, no stop, no more bytes: only the receiver's timer can write them out.
    ASSERT_TRUE(h.run_until([&] { return device_bytes_on_disk(dir.file("quiet.cap")) == rx; }, 2s));
    EXPECT_LT(std::chrono::steady_clock::now() - t_last, 500ms);
    const RecordingState rec = h.receiver->recording();
    EXPECT_TRUE(rec.active);
    EXPECT_EQ(rec.path, dir.file("quiet.cap"));
    EXPECT_EQ(rec.bytes, size_of(rec.path));
    EXPECT_EQ(rec.buffered, 0U);
    EXPECT_TRUE(rec.stopped_reason.empty());
    EXPECT_EQ(h.count("recording to " + dir.file("quiet.cap")), 1U) << h.log_text.str();
}

TEST(ReceiverRecordingTest, WithoutTheTimerBytesWaitUntilStopFlushesThem) {
    // The control for the test above: a flush interval of an hour leaves quiet bytes in memory
    // (nothing else flushes), and stop() writes them.
    test::TempDir dir;
    Harness h(dir.file("held.cap"));
    h.options.record_flush_interval = std::chrono::hours(1);
    h.make();
    h.receiver->start();
    ASSERT_TRUE(h.run_until([&] { return h.listener.samples >= 40; }, 3s));
    const std::uint64_t rx = h.receiver->stats().bytes_read;
    h.run_until([] { return false; }, 600ms);
    EXPECT_LT(device_bytes_on_disk(dir.file("held.cap")), rx);
    EXPECT_GT(h.receiver->recording().buffered, 0U);
    h.receiver->stop();
    EXPECT_EQ(device_bytes_on_disk(dir.file("held.cap")), rx);
}

TEST(ReceiverRecordingTest, AnExistingCaptureOrSymlinkIsSkippedAndTheLogSaysSo) {
    test::TempDir dir;
    spit(dir.file("rec.cap"), "yesterday's crash");
    spit(dir.file("target"), "someone else's file");
    fs::create_symlink(dir.file("target"), dir.file("rec.1.cap"));
    Harness h(dir.file("rec.cap"));
    h.make();
    h.receiver->start();
    ASSERT_TRUE(h.run_until([&] { return h.listener.samples >= 40; }, 3s));
    h.receiver->stop();
    EXPECT_EQ(h.receiver->recording().path, dir.file("rec.2.cap"));
    EXPECT_EQ(slurp(dir.file("rec.cap")), "yesterday's crash");
    EXPECT_EQ(slurp(dir.file("target")), "someone else's file");
    EXPECT_GT(device_bytes_on_disk(dir.file("rec.2.cap")), 0U);
    EXPECT_EQ(h.count("warning: recording to " + dir.file("rec.2.cap")), 1U) << h.log_text.str();
    EXPECT_EQ(h.count(dir.file("rec.1.cap") + " is a symbolic link, not followed"), 1U)
        << h.log_text.str();
}

TEST(ReceiverRecordingTest, AMissingDirectoryFailsStart) {
    test::TempDir dir;
    Harness h(dir.file("no/such/dir/rec.cap"));
    h.make();
    EXPECT_THROW(h.receiver->start(), std::system_error);
}

TEST(ReceiverRecordingTest, ReopenClosesTheFileAndTheNextBytesGoToANewOne) {
    test::TempDir dir;
    const std::string first = dir.file("rec.cap");
    Harness h(first);
    h.make();
    h.receiver->start();
    ASSERT_TRUE(h.run_until([&] { return h.listener.samples >= 40; }, 3s));
    h.receiver->reopen_recording();
    RecordingState rec = h.receiver->recording();
    EXPECT_TRUE(rec.active);
    EXPECT_EQ(rec.path, first);
    EXPECT_EQ(rec.bytes, size_of(first));
    const std::string closed = slurp(first);
    const Capture c1 = Capture::load(first, TailPolicy::Strict);
    EXPECT_EQ(c1.device_bytes().size(), h.receiver->stats().bytes_read);

    h.push_frames(5);
    ASSERT_TRUE(h.run_until([&] { return h.listener.samples >= 60; }, 3s));
    EXPECT_EQ(h.receiver->recording().path, dir.file("rec.1.cap"));
    h.receiver->stop();
    EXPECT_EQ(slurp(first), closed) << "the closed file is left alone";
    const Capture c2 = Capture::load(dir.file("rec.1.cap"), TailPolicy::Strict);
    ASSERT_FALSE(c2.records.empty());
    EXPECT_EQ(c2.device_bytes().size(), 5 * test::rest_frame(0).size());
    EXPECT_EQ(c2.metadata.at("mode"), "8-bit");
    EXPECT_EQ(c2.metadata.count("recorded"), 1U);
}

TEST(ReceiverRecordingTest, ReopenWithoutARecordingDoesNothing) {
    test::TempDir dir;
    Harness h("");
    h.make();
    h.receiver->start();
    ASSERT_TRUE(h.run_until([&] { return h.listener.samples >= 40; }, 3s));
    h.receiver->reopen_recording();
    h.push_frames(2);
    ASSERT_TRUE(h.run_until([&] { return h.listener.samples >= 48; }, 3s));
    const RecordingState rec = h.receiver->recording();
    EXPECT_FALSE(rec.active);
    EXPECT_TRUE(rec.path.empty());
    EXPECT_TRUE(rec.stopped_reason.empty());
    EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(ReceiverRecordingTest, AFullDiskStopsRecordingAtARecordBoundaryAndSamplesKeepComing) {
    test::TempDir dir;
    const std::string path = dir.file("full.cap");
    constexpr rlim_t kLimit = 1000;
    auto kv = in_limited_child(kLimit, [&] {
        Harness h(path);
        h.make();
        h.receiver->start();
        if (!h.run_until([&] { return h.listener.samples >= 40; }, 3s)) {
            return std::string("error=no samples\n");
        }
        // Keep streaming until the recording hits the limit.
        const auto deadline = std::chrono::steady_clock::now() + 10s;
        while (h.receiver->recording().active && std::chrono::steady_clock::now() < deadline) {
            h.push_frames(2);
            h.run_until([] { return false; }, 20ms);
        }
        const std::size_t at_stop = h.listener.samples;
        h.push_frames(10);
        h.run_until([&] { return h.listener.samples >= at_stop + 40; }, 3s);
        const RecordingState rec = h.receiver->recording();
        std::string reason = rec.stopped_reason;
        std::replace(reason.begin(), reason.end(), '\n', ' ');
        return "active=" + std::to_string(rec.active) + "\nreason=" + reason +
               "\nbytes=" + std::to_string(rec.bytes) + "\npath=" + rec.path +
               "\nat_stop=" + std::to_string(at_stop) +
               "\nafter=" + std::to_string(h.listener.samples) +
               "\nerrors=" + std::to_string(h.count("error: ")) + "\nerror_line=" +
               std::to_string(
                   h.count("error: recording to " + path + " stopped: File too large;")) +
               "\n";
    });
    EXPECT_EQ(kv["active"], "0");
    EXPECT_NE(kv["reason"].find("File too large"), std::string::npos) << kv["reason"];
    EXPECT_NE(kv["reason"].find("after the last complete record"), std::string::npos);
    EXPECT_EQ(kv["path"], path);
    EXPECT_EQ(kv["errors"], "1") << "one error line";
    EXPECT_EQ(kv["error_line"], "1");
    // Streaming went on: ten more frames, forty more samples, after the recording stopped.
    EXPECT_GE(std::stoul(kv["after"]), std::stoul(kv["at_stop"]) + 40);
    // The file ends at a record boundary within the limit; it reads back with nothing cut.
    EXPECT_EQ(std::to_string(size_of(path)), kv["bytes"]);
    EXPECT_LE(size_of(path), kLimit);
    const Capture c = Capture::load(path, TailPolicy::Strict);
    EXPECT_FALSE(c.truncated_tail);
    EXPECT_GT(c.device_bytes().size(), 0U);
}

// --- Readers: a cut last record ------------------------------------------------------------

/// A capture of three records written by CaptureWriter, and where its last record starts.
std::string three_record_capture(const test::TempDir& dir, std::size_t& last_start) {
    const std::string path = dir.file("whole.cap");
    CaptureWriter w;
    w.open(path, {{"device", "/dev/ttyACM0"}});
    std::error_code ec;
    w.append(Direction::ToDevice, nanoseconds{0}, to_bytes("R"), ec);
    w.append(Direction::FromDevice, nanoseconds{10}, to_bytes("N"), ec);
    w.flush();
    last_start = static_cast<std::size_t>(w.bytes_written());
    w.append(Direction::FromDevice, nanoseconds{20}, to_bytes("[0102030405]"), ec);
    w.close();
    return slurp(path);
}

TEST(CaptureTailTest, EveryCutOfTheLastRecordLoadsTheEarlierRecordsAndReportsTheRest) {
    test::TempDir dir;
    std::size_t start = 0;
    const std::string whole = three_record_capture(dir, start);
    ASSERT_EQ(whole.size(), start + kRecordHeader + 12);
    const std::string path = dir.file("cut.cap");
    for (std::size_t cut = start + 1; cut < whole.size(); ++cut) {
        SCOPED_TRACE("cut at " + std::to_string(cut));
        spit(path, std::string_view(whole).substr(0, cut));
        const Capture c = Capture::load(path);
        ASSERT_EQ(c.records.size(), 2U);
        EXPECT_EQ(c.records[1].bytes, to_bytes("N"));
        EXPECT_EQ(c.metadata.at("device"), "/dev/ttyACM0");
        ASSERT_TRUE(c.truncated_tail);
        EXPECT_EQ(c.truncated_tail->offset, start);
        EXPECT_EQ(c.truncated_tail->bytes, cut - start);
        const std::string warning = c.truncation_warning(path);
        EXPECT_NE(
            warning.find(path + ": last record truncated at byte offset " + std::to_string(start)),
            std::string::npos)
            << warning;
        EXPECT_NE(warning.find("ignored the last " + std::to_string(cut - start) + " byte"),
                  std::string::npos)
            << warning;
        EXPECT_NE(warning.find("the 2 complete records"), std::string::npos) << warning;
        try {
            (void)Capture::load(path, TailPolicy::Strict);
            ADD_FAILURE() << "strict load accepted a cut record";
        } catch (const std::system_error& e) {
            EXPECT_EQ(e.code(), make_error_code(Errc::BadCapture));
            EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
        }
    }
    spit(path, whole);
    EXPECT_FALSE(Capture::load(path, TailPolicy::Strict).truncated_tail);
}

TEST(CaptureTailTest, DamageBeforeTheLastRecordStaysAnError) {
    test::TempDir dir;
    std::size_t start = 0;
    std::string bytes = three_record_capture(dir, start);
    bytes[start - kRecordHeader - 1] = '\x05';  // the second record's direction
    bytes.resize(bytes.size() - 3);             // and a cut tail as well
    EXPECT_THROW((void)Capture::parse(to_bytes(bytes), "x.cap"), std::system_error);
}

// --- The tools: a warning and --strict -----------------------------------------------------

struct ToolRun {
    int status = -1;
    std::string err;
    std::string out;
};

/// Runs a program built next to this test (build/tools/zstar-dump, build/daemon/zstar-replay).
ToolRun run_tool(const std::string& exe,
                 const std::vector<std::string>& args,
                 const test::TempDir& dir) {
    ToolRun r;
    const std::string out_path = dir.file("tool.out");
    const std::string err_path = dir.file("tool.err");
    const pid_t pid = ::fork();
    if (pid == 0) {
        const int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
        const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
        ::dup2(out, 1);
        ::dup2(err, 2);
        std::vector<std::string> all{exe};
        all.insert(all.end(), args.begin(), args.end());
        std::vector<char*> argv;
        for (auto& a : all) {
            argv.push_back(a.data());
        }
        argv.push_back(nullptr);
        ::execv(exe.c_str(), argv.data());
        ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = slurp(out_path);
    r.err = slurp(err_path);
    return r;
}

std::string sibling_program(const std::string& relative) {
    std::error_code ec;
    const fs::path self = fs::read_symlink("/proc/self/exe", ec);
    if (ec) {
        return {};
    }
    const fs::path exe = self.parent_path().parent_path() / relative;
    return fs::exists(exe, ec) ? exe.string() : std::string();
}

TEST(CaptureTailToolsTest, DumpAndReplayWarnAndUseTheCompleteRecordsUnlessStrict) {
    const std::string capture = test::test_data_dir() + "/captures/sim-4sensors-60hz.cap";
    const std::string whole = slurp(capture);
    ASSERT_FALSE(whole.empty());
    const Capture full = Capture::load(capture, TailPolicy::Strict);
    ASSERT_GE(full.records.size(), 2U);
    const std::size_t last_start = whole.size() - kRecordHeader - full.records.back().bytes.size();
    test::TempDir dir;
    const std::string path = dir.file("cut.cap");
    const std::size_t cut = last_start + 7;  // inside the last record's header
    spit(path, std::string_view(whole).substr(0, cut));
    const std::string expect = path + ": last record truncated at byte offset " +
                               std::to_string(last_start) + ": ignored the last 7 bytes";

    const std::vector<std::pair<std::string, std::vector<std::string>>> tools = {
        {"tools/zstar-dump", {"--quiet"}}, {"daemon/zstar-replay", {"--no-path"}}};
    bool ran = false;
    for (const auto& [relative, flags] : tools) {
        const std::string exe = sibling_program(relative);
        if (exe.empty()) {
            continue;  // not built in this tree
        }
        ran = true;
        SCOPED_TRACE(exe);
        std::vector<std::string> args = flags;
        args.push_back(path);
        const ToolRun lenient = run_tool(exe, args, dir);
        EXPECT_EQ(lenient.status, 0) << lenient.err;
        EXPECT_EQ(std::count(lenient.err.begin(), lenient.err.end(), '\n'), 1) << lenient.err;
        EXPECT_NE(lenient.err.find("warning: " + expect), std::string::npos) << lenient.err;
        EXPECT_FALSE(lenient.out.empty());

        args.insert(args.begin(), "--strict");
        const ToolRun strict = run_tool(exe, args, dir);
        EXPECT_NE(strict.status, 0) << strict.err;
        EXPECT_NE(strict.err.find("truncated"), std::string::npos) << strict.err;
        EXPECT_EQ(strict.err.find("warning"), std::string::npos) << strict.err;
    }
    if (!ran) {
        GTEST_SKIP() << "zstar-dump and zstar-replay are not built next to this test";
    }
}

}  // namespace
}  // namespace zstar::driver::capture_faults_test
