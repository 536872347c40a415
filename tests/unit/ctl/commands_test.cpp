// zstarctl's subcommands against a missing daemon and against the fake daemon.
#include "commands.hpp"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "connection.hpp"
#include "fake_daemon.hpp"
#include "test_util.hpp"

namespace zstar::ctl {
namespace {

const char* const kStroke =
    R"({"class":"STROKE","sensor":0,"stroke":4,"t_start":14.91,"t_end":15.72,"press":15.02,)"
    R"("release":15.60,"displacement":[0.0021,0.0297,-0.0004],"distance":0.02977,)"
    R"("confidence":0.93,"reasons":[],"path":[[14.91,0,0,0],[15.3,0.001,0.015,0],)"
    R"([15.72,0.0021,0.0297,-0.0004]]})";

std::string read_file(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

struct Streams {
    std::istringstream in;
    std::ostringstream out, err;
    Io io{in, out, err};
};

TEST(ConnectionTest, MissingDaemonGivesTheHelpfulMessageAndExit1) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    Streams s;
    EXPECT_EQ(run_status(path, false, s.io), 1);
    EXPECT_EQ(s.err.str(),
              "zstarctl: zstard is not running (no socket at " + path +
                  "); start it with `zstard` or `systemctl start zstard`\n");
    Streams w;
    EXPECT_EQ(run_watch(path, WatchOptions{}, w.io), 1);
    EXPECT_EQ(w.err.str(), s.err.str());
}

TEST(ConnectionTest, StaleSocketSaysNothingListens) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    // Bound but never listening: what a crashed daemon leaves behind.
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
    ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
    Streams s;
    EXPECT_EQ(run_devices(path, false, s.io), 1);
    ::close(fd);
    EXPECT_EQ(s.err.str(),
              "zstarctl: zstard is not running (nothing listens on " + path +
                  "); start it with `zstard` or `systemctl start zstard`\n");
}

TEST(ConnectionTest, MessagesForEachConnectFailure) {
    EXPECT_EQ(connect_error_message("/run/zstard/zstard.sock", EACCES),
              "permission denied on /run/zstard/zstard.sock: add yourself to the zstar group");
    EXPECT_EQ(connect_error_message("/x", ENOENT),
              "zstard is not running (no socket at /x); start it with `zstard` or `systemctl "
              "start zstard`");
    EXPECT_EQ(connect_error_message("/x", ENOTSOCK), "/x is not a socket: is --socket right?");
}

TEST(ConnectionTest, PermissionDeniedNamesTheGroup) {
    if (::geteuid() == 0) {
        GTEST_SKIP() << "root ignores socket permissions";
    }
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    test::FakeDaemon daemon(path, {});
    ASSERT_EQ(::chmod(path.c_str(), 0), 0);
    Streams s;
    EXPECT_EQ(run_status(path, false, s.io), 1);
    EXPECT_EQ(s.err.str(),
              "zstarctl: permission denied on " + path + ": add yourself to the zstar group\n");
}

TEST(WatchTest, PrintsStrokesAndDevicesAndExits1WhenTheDaemonCloses) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    std::atomic<bool> watched{false};
    int ticks = 0;
    test::FakeDaemon daemon(
        path,
        [&](const std::string& request, const test::FakeDaemon::Send& send) {
            if (request.rfind("?WATCH=", 0) == 0) {
                send(R"({"class":"WATCH","enable":true})");
                watched = true;
            }
        },
        [&](const test::FakeDaemon::Send& send) {
            if (!watched) {
                return true;
            }
            switch (ticks++) {
                case 0:
                    send(
                        R"({"class":"DEVICE","path":"/dev/ttyACM0","activated":true,"state":"streaming"})");
                    break;
                case 1:
                    send(R"({"class":"STROKE_START","sensor":0,"stroke":4,"t":15.02})");
                    send(
                        R"({"class":"POSITION","sensor":0,"stroke":4,"t":15.1,"position":[0.001,0.01,0],"provisional":true})");
                    send(R"({"class":"FUTURE_THING","x":1})");
                    send(kStroke);
                    break;
                case 2:
                    send(
                        R"({"class":"DEVICE","path":"/dev/ttyACM0","activated":false,"state":"absent"})");
                    break;
                default:
                    return false;  // the daemon goes away
            }
            return true;
        });
    Streams s;
    EXPECT_EQ(run_watch(path, WatchOptions{}, s.io), 1);
    EXPECT_EQ(s.out.str(),
              "receiver /dev/ttyACM0 connected\n"
              "stroke 4: 2.98 cm  (dx +0.21 dy +2.97 cm)  0.58 s  confidence 0.93\n"
              "receiver /dev/ttyACM0 lost (absent)\n");
    EXPECT_EQ(s.err.str(), "zstarctl: zstard closed the connection\n");
    const auto requests = daemon.requests();
    ASSERT_EQ(requests.size(), 1U);
    EXPECT_EQ(
        requests[0],
        R"(?WATCH={"enable":true,"samples":false,"positions":true,"strokes":true,"path":false};)");
}

TEST(WatchTest, JsonPassesLinesThroughAndCtrlCExits0) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    test::FakeDaemon daemon(path,
                            [&](const std::string& request, const test::FakeDaemon::Send& send) {
                                if (request.rfind("?WATCH=", 0) == 0) {
                                    send(kStroke);
                                }
                            });
    Streams s;
    // "Ctrl-C" once the stroke has been passed through.
    s.io.stop_requested = [&] {
        return s.out.str().find("STROKE") != std::string::npos;
    };
    WatchOptions options;
    options.json = true;
    options.sensor = 1;
    options.rate_hz = 30;
    EXPECT_EQ(run_watch(path, options, s.io), 0);
    EXPECT_EQ(s.out.str(),
              std::string(
                  R"({"class":"VERSION","release":"0.1.0-fake","proto_major":1,"proto_minor":0})") +
                  "\n" + kStroke + "\n");
    EXPECT_NE(daemon.requests().at(0).find(R"("sensor":1,"rate":30)"), std::string::npos);
}

TEST(RecordTest, WritesEveryLineAndCountsSamplesAndStrokes) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    std::atomic<bool> watched{false};
    int ticks = 0;
    test::FakeDaemon daemon(
        path,
        [&](const std::string& request, const test::FakeDaemon::Send&) {
            watched = request.rfind("?WATCH=", 0) == 0;
        },
        [&](const test::FakeDaemon::Send& send) {
            if (!watched) {
                return true;
            }
            if (ticks < 10) {
                send(R"({"class":"SAMPLE","sensor":0,"t":)" + std::to_string(ticks) +
                     R"(,"acc":[0,0,9.8],"buttons":0})");
            } else if (ticks == 10) {
                send(kStroke);
            } else {
                return false;
            }
            ++ticks;
            return true;
        });
    Streams s;
    RecordOptions options;
    options.file = dir.file("rec.ndjson");
    EXPECT_EQ(run_record(path, options, s.io), 1);  // the daemon closed
    const std::string text = read_file(options.file);
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 12);  // VERSION + 10 + STROKE
    EXPECT_NE(s.out.str().find("10 samples, 1 strokes"), std::string::npos) << s.out.str();
    EXPECT_NE(daemon.requests().at(0).find(R"("samples":true)"), std::string::npos);
    EXPECT_NE(daemon.requests().at(0).find(R"("path":true)"), std::string::npos);

    // ... and plot --from draws the recorded stroke.
    PlotOptions plot;
    plot.from = options.file;
    plot.out = dir.file("strokes.svg");
    Streams p;
    EXPECT_EQ(run_plot("", plot, p.io), 0) << p.err.str();
    const std::string svg = read_file(plot.out);
    EXPECT_NE(svg.find("<polyline class=\"stroke\" data-stroke=\"4\""), std::string::npos);
    EXPECT_EQ(p.out.str(), "wrote " + plot.out + " (1 stroke)\n");
}

TEST(PlotTest, LiveWaitsForNStrokesAndKeepsTheLast) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    test::FakeDaemon daemon(
        path, [&](const std::string& request, const test::FakeDaemon::Send& send) {
            if (request.rfind("?WATCH=", 0) == 0) {
                for (int i = 1; i <= 3; ++i) {
                    std::string line = kStroke;
                    line.replace(line.find("\"stroke\":4"), 10, "\"stroke\":" + std::to_string(i));
                    send(line);
                }
            }
        });
    PlotOptions plot;
    plot.last = 2;
    plot.wait = true;  // the old behaviour: new strokes only (plot_history_test.cpp: the history)
    plot.out = dir.file("live.svg");
    Streams s;
    EXPECT_EQ(run_plot(path, plot, s.io), 0) << s.err.str();
    const std::string svg = read_file(plot.out);
    EXPECT_EQ(svg.find("data-stroke=\"3\""), std::string::npos);  // only two asked for
    EXPECT_NE(svg.find("data-stroke=\"1\""), std::string::npos);
    EXPECT_NE(svg.find("data-stroke=\"2\""), std::string::npos);
    EXPECT_NE(s.out.str().find("[2/2] stroke 2: 2.98 cm"), std::string::npos) << s.out.str();
}

TEST(StatusTest, AsksAndPrintsTheTable) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    test::FakeDaemon daemon(path, [](const std::string& request, const test::FakeDaemon::Send& send) {
        if (request == "?STATUS;") {
            send(R"({"class":"STATUS","frames":10,"samples":40,"lost_frames":0,"per_client":[]})");
        }
    });
    Streams s;
    EXPECT_EQ(run_status(path, false, s.io), 0) << s.err.str();
    EXPECT_NE(s.out.str().find("frames"), std::string::npos);
    EXPECT_NE(s.out.str().find("40"), std::string::npos);
    EXPECT_NE(s.out.str().find("(none)"), std::string::npos);
}

}  // namespace
}  // namespace zstar::ctl
