// `zstarctl plot --last N` live: the daemon's stroke history (?STROKES, 1.4) drawn at once,
// what it says when there are fewer, and the fall back to waiting (--wait, a daemon before 1.4,
// an empty history), against the fake daemon.
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "commands.hpp"
#include "fake_daemon.hpp"
#include "test_util.hpp"

namespace zstar::ctl::plot_history_test {
namespace {

/// A STROKE line numbered `n`, with a short path.
std::string stroke(int n) {
    return R"({"class":"STROKE","sensor":0,"stroke":)" + std::to_string(n) +
           R"(,"t_start":14.91,"t_end":15.72,"press":15.02,"release":15.60,)"
           R"("displacement":[0.0021,0.0297,-0.0004],"distance":0.02977,"confidence":0.93,)"
           R"("reasons":[],"path":[[14.91,0,0,0],[15.3,0.001,0.015,0],)"
           R"([15.72,0.0021,0.0297,-0.0004]]})";
}

std::string summary(int count, int limit) {
    return R"({"class":"STROKES","count":)" + std::to_string(count) + R"(,"limit":)" +
           std::to_string(limit) + "}";
}

std::string read_file(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

std::size_t polylines(const std::string& svg) {
    std::size_t n = 0;
    for (auto at = svg.find("<polyline class=\"stroke\""); at != std::string::npos;
         at = svg.find("<polyline class=\"stroke\"", at + 1)) {
        ++n;
    }
    return n;
}

bool asked_to_watch(const test::FakeDaemon& daemon) {
    for (const auto& r : daemon.requests()) {
        if (r.rfind("?WATCH=", 0) == 0) {
            return true;
        }
    }
    return false;
}

struct Streams {
    std::istringstream in;
    std::ostringstream out, err;
    Io io{in, out, err};
};

/// A daemon of 1.4 that keeps strokes 1..`kept` (at most `limit`) and answers ?STROKES with
/// the last ones asked for; on ?WATCH it streams 50 strokes from 100 on.
struct HistoryDaemon {
    HistoryDaemon(const std::string& path, int kept, int limit)
        : daemon(path,
                 [kept, limit](const std::string& request, const test::FakeDaemon::Send& send) {
                     if (request.rfind("?STROKES", 0) == 0) {
                         int last = kept;
                         if (const auto at = request.find("\"last\":"); at != std::string::npos) {
                             last = std::min(kept, std::stoi(request.substr(at + 7)));
                         }
                         for (int n = kept - last + 1; n <= kept; ++n) {
                             send(stroke(n));
                         }
                         send(summary(last, limit));
                     } else if (request.rfind("?WATCH=", 0) == 0) {
                         for (int n = 100; n < 150; ++n) {  // enough for any test to stop waiting
                             send(stroke(n));
                         }
                     }
                 }) {}
    test::FakeDaemon daemon;
};

TEST(PlotHistoryTest, DrawsTheDaemonsLastStrokesAtOnceWithoutWatching) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    HistoryDaemon d(path, 10, 32);
    PlotOptions plot;
    plot.last = 3;
    plot.out = dir.file("last.svg");
    Streams s;
    EXPECT_EQ(run_plot(path, plot, s.io), 0) << s.err.str();
    EXPECT_EQ(s.out.str(), "wrote " + plot.out + " (3 strokes)\n");
    EXPECT_EQ(s.err.str(), "");
    const std::string svg = read_file(plot.out);
    EXPECT_EQ(polylines(svg), 3U);
    for (const char* n : {"8", "9", "10"}) {
        EXPECT_NE(svg.find(std::string("data-stroke=\"") + n + "\""), std::string::npos) << n;
    }
    ASSERT_FALSE(d.daemon.requests().empty());
    EXPECT_EQ(d.daemon.requests().front(), R"(?STROKES={"last":3,"path":true};)");
    EXPECT_FALSE(asked_to_watch(d.daemon));
}

/// Fewer strokes than asked: zstarctl draws what there is and says why there are fewer.
TEST(PlotHistoryTest, SaysWhyItDrewFewerThanAsked) {
    struct Case {
        int kept;                   ///< strokes the daemon has
        int limit;                  ///< its daemon.stroke_history
        int asked;                  ///< --last
        std::optional<int> sensor;  ///< --sensor
        const char* request;
        const char* said;
    };
    const Case cases[] = {
        {5,
         32,
         8,
         0,
         R"(?STROKES={"last":8,"sensor":0,"path":true};)",
         "drew 5 of the 8 strokes asked: zstard had only 5 of sensor 0"},
        {32,
         32,
         40,
         std::nullopt,
         R"(?STROKES={"last":40,"path":true};)",
         "drew 32 of the 40 strokes asked: zstard keeps 32"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.said);
        const test::TempDir dir;
        const std::string path = dir.file("zstard.sock");
        HistoryDaemon d(path, c.kept, c.limit);
        PlotOptions plot;
        plot.last = c.asked;
        plot.sensor = c.sensor;
        plot.out = dir.file("few.svg");
        Streams s;
        EXPECT_EQ(run_plot(path, plot, s.io), 0) << s.err.str();
        const auto drawn = static_cast<std::size_t>(std::min(c.kept, c.limit));
        EXPECT_NE(s.out.str().find(c.said), std::string::npos) << s.out.str();
        EXPECT_NE(s.out.str().find("(" + std::to_string(drawn) + " strokes)"), std::string::npos)
            << s.out.str();
        EXPECT_EQ(polylines(read_file(plot.out)), drawn);
        ASSERT_FALSE(d.daemon.requests().empty());
        EXPECT_EQ(d.daemon.requests().front(), c.request);
        EXPECT_FALSE(asked_to_watch(d.daemon));
    }
}

/// A daemon before 1.4 answers ERROR: zstarctl says so and waits for new strokes instead.
TEST(PlotHistoryTest, FallsBackToWaitingWhenTheDaemonPredatesTheHistory) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    test::FakeDaemon daemon(
        path, [](const std::string& request, const test::FakeDaemon::Send& send) {
            if (request.rfind("?STROKES", 0) == 0) {
                send(R"({"class":"ERROR","message":"unknown request ?STROKES"})");
            } else if (request.rfind("?WATCH=", 0) == 0) {
                send(stroke(7));
                send(stroke(8));
            }
        });
    PlotOptions plot;
    plot.last = 2;
    plot.out = dir.file("old.svg");
    Streams s;
    EXPECT_EQ(run_plot(path, plot, s.io), 0) << s.err.str();
    EXPECT_NE(s.err.str().find("predates protocol 1.4"), std::string::npos) << s.err.str();
    EXPECT_NE(s.err.str().find("unknown request ?STROKES"), std::string::npos) << s.err.str();
    EXPECT_NE(s.err.str().find("waiting for 2 new strokes"), std::string::npos) << s.err.str();
    EXPECT_NE(s.out.str().find("waiting for 2 strokes"), std::string::npos) << s.out.str();
    EXPECT_NE(s.out.str().find("[2/2] stroke 8"), std::string::npos) << s.out.str();
    const std::string svg = read_file(plot.out);
    EXPECT_NE(svg.find("data-stroke=\"7\""), std::string::npos);
    EXPECT_NE(svg.find("data-stroke=\"8\""), std::string::npos);
    const auto requests = daemon.requests();
    ASSERT_EQ(requests.size(), 2U);
    EXPECT_EQ(requests[0].rfind("?STROKES=", 0), 0U);
    EXPECT_EQ(requests[1].rfind("?WATCH=", 0), 0U);
}

TEST(PlotHistoryTest, AnEmptyHistoryWaitsForNewStrokes) {
    for (const int limit : {32, 0}) {
        const test::TempDir dir;
        const std::string path = dir.file("zstard.sock");
        HistoryDaemon d(path, 0, limit);
        PlotOptions plot;
        plot.last = 2;
        plot.out = dir.file("empty.svg");
        Streams s;
        EXPECT_EQ(run_plot(path, plot, s.io), 0) << s.err.str();
        EXPECT_NE(s.err.str().find(limit == 0 ? "keeps no strokes (its daemon.stroke_history is 0)"
                                              : "has no finished stroke yet"),
                  std::string::npos)
            << s.err.str();
        EXPECT_TRUE(asked_to_watch(d.daemon));
        const std::string svg = read_file(plot.out);
        EXPECT_NE(svg.find("data-stroke=\"101\""), std::string::npos);
        EXPECT_EQ(polylines(svg), 2U);
    }
}

TEST(PlotHistoryTest, WaitAsksForNoHistory) {
    const test::TempDir dir;
    const std::string path = dir.file("zstard.sock");
    HistoryDaemon d(path, 10, 32);
    PlotOptions plot;
    plot.last = 2;
    plot.wait = true;
    plot.out = dir.file("wait.svg");
    Streams s;
    EXPECT_EQ(run_plot(path, plot, s.io), 0) << s.err.str();
    const std::string svg = read_file(plot.out);
    EXPECT_NE(svg.find("data-stroke=\"100\""), std::string::npos);
    EXPECT_NE(svg.find("data-stroke=\"101\""), std::string::npos);
    for (const auto& r : d.daemon.requests()) {
        EXPECT_NE(r.rfind("?STROKES", 0), 0U) << r;
    }
}

}  // namespace
}  // namespace zstar::ctl::plot_history_test
