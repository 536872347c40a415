// OpenIGTLink end to end: the zstard binary on a fake receiver (its built-in one, or zstar-fake on
// a pty that the test stops and restarts), clients written with Debian's OpenIGTLink library
// (igtl::ClientSocket, igtl::MessageHeader, igtl::TransformMessage ...), and Debian's own example
// ReceiveClient. Strokes are cross-checked against the same daemon's Unix-socket STROKE lines.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <igtlTrackingDataMessage.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "igtl_client.hpp"
#include "process.hpp"
#include "socket_client.hpp"
#include "test_util.hpp"

namespace zstar {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;
using test::IgtlClient;
using test::IgtlMessage;
using test::Matrix;
using test::Process;
using test::slurp;

constexpr int kStatusOk = 1;
constexpr int kStatusNotFound = 4;
constexpr int kStatusTimeOut = 7;
constexpr int kStatusNotReady = 13;
constexpr int kStatusNotPresent = 16;
constexpr int kStatusShutDown = 19;

double wall_now() {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch())
        .count();
}

/// R R^T = I and det R = 1 (within 1e-5), last row 0 0 0 1: a rigid transform.
::testing::AssertionResult is_rigid(const Matrix& m) {
    for (std::size_t r = 0; r < 3; ++r) {
        for (std::size_t c = 0; c < 3; ++c) {
            double dot = 0;
            for (std::size_t k = 0; k < 3; ++k) {
                dot += m[r][k] * m[c][k];
            }
            if (std::abs(dot - (r == c ? 1.0 : 0.0)) > 1e-5) {
                return ::testing::AssertionFailure() << "R R^T(" << r << "," << c << ") = " << dot;
            }
        }
    }
    const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                       m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                       m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if (std::abs(det - 1.0) > 1e-5) {
        return ::testing::AssertionFailure() << "det R = " << det;
    }
    if (m[3][0] != 0 || m[3][1] != 0 || m[3][2] != 0 || m[3][3] != 1) {
        return ::testing::AssertionFailure() << "last row is not 0 0 0 1";
    }
    return ::testing::AssertionSuccess();
}

/// The messages a test received, printed when it fails: a test that fails once in many runs
/// (StrokesArrive... has) should say what the stream looked like.
class MessageTrace {
public:
    MessageTrace() = default;
    MessageTrace(const MessageTrace&) = delete;
    MessageTrace& operator=(const MessageTrace&) = delete;
    ~MessageTrace() {
        if (::testing::Test::HasFailure()) {
            std::fprintf(stderr,
                         "the last %zu of %zu OpenIGTLink messages received (when, type, "
                         "device, time stamp):\n%s",
                         lines_.size(),
                         count_,
                         text().c_str());
        }
    }
    void add(const IgtlMessage& m) {
        if (count_ == 0) {
            first_ = m.received;
        }
        const double at = std::chrono::duration<double>(m.received - first_).count();
        char line[200];
        std::snprintf(line,
                      sizeof line,
                      "  +%.3f s: %s %s %.6f\n",
                      at,
                      m.type.c_str(),
                      m.device.c_str(),
                      m.timestamp);
        lines_.emplace_back(line);
        if (lines_.size() > kKept) {
            lines_.erase(lines_.begin());
        }
        ++count_;
    }

private:
    static constexpr std::size_t kKept = 400;
    [[nodiscard]] std::string text() const {
        std::string out;
        for (const std::string& l : lines_) {
            out += l;
        }
        return out;
    }
    std::vector<std::string> lines_;
    std::size_t count_ = 0;
    std::chrono::steady_clock::time_point first_;
};

/// Collects the STROKE lines of one Unix-socket client (WATCH without path) on its own thread.
class StrokeCollector {
public:
    explicit StrokeCollector(std::string path)
        : thread_([this, p = std::move(path)] { run(p); }) {}
    ~StrokeCollector() {
        stop_ = true;
        thread_.join();
    }
    StrokeCollector(const StrokeCollector&) = delete;
    StrokeCollector& operator=(const StrokeCollector&) = delete;

    [[nodiscard]] bool watching() const { return watching_; }
    /// STROKE lines by stroke number.
    [[nodiscard]] std::map<int, json> strokes() const {
        const std::lock_guard lock(mutex_);
        return strokes_;
    }
    [[nodiscard]] std::string error() const {
        const std::lock_guard lock(mutex_);
        return error_;
    }

private:
    void run(const std::string& path) {
        std::unique_ptr<test::SocketClient> client;
        test::wait_until(
            [&] {
                client = std::make_unique<test::SocketClient>(path);
                return client->connected() || stop_;
            },
            5s);
        if (!client->connected() ||
            test::json_class(client->read_line(2s).value_or("")) != "VERSION") {
            fail("no VERSION banner on " + path);
            return;
        }
        client->send(R"(?WATCH={"enable":true,"positions":false,"path":false};)");
        if (!client->read_class("WATCH", 2s)) {
            fail("no WATCH reply");
            return;
        }
        watching_ = true;
        while (!stop_ && !client->closed_by_peer()) {
            if (auto line = client->read_class("STROKE", 50ms)) {
                const auto j = json::parse(*line);
                const int number = j.value("stroke", -1);
                const std::lock_guard lock(mutex_);
                strokes_[number] = j;
            }
        }
    }
    void fail(const std::string& why) {
        const std::lock_guard lock(mutex_);
        error_ = why;
    }

    mutable std::mutex mutex_;
    std::map<int, json> strokes_;
    std::string error_;
    std::atomic<bool> stop_{false};
    std::atomic<bool> watching_{false};
    std::thread thread_;
};

class IgtlZstardTest : public ::testing::Test {
protected:
    void SetUp() override {
        if (::access("/dev/ptmx", R_OK | W_OK) != 0) {
            GTEST_SKIP() << "/dev/ptmx is not available";
        }
        socket_ = dir_.file("zstard.sock");
        log_ = dir_.file("zstard.log");
        link_ = dir_.file("zstar3");
    }

    /// zstard with `args` and --igtl-port on a port that was free; returns once it accepts
    /// OpenIGTLink connections. Retries with another port if one was taken meanwhile.
    void start_zstard(const std::vector<std::string>& args) {
        for (int attempt = 0; attempt < 5; ++attempt) {
            port_ = test::free_tcp_port();
            ASSERT_NE(port_, 0);
            std::vector<std::string> argv{ZSTARD_EXE,
                                          "--socket",
                                          socket_,
                                          "--igtl-port",
                                          std::to_string(port_),
                                          "--log-level",
                                          "debug"};
            argv.insert(argv.end(), args.begin(), args.end());
            zstard_ = std::make_unique<Process>(argv, log_);
            ASSERT_TRUE(zstard_->started());
            const std::string listening =
                "OpenIGTLink server on 127.0.0.1:" + std::to_string(port_);
            std::optional<int> exited;
            const bool up = test::wait_until(
                [&] {
                    exited = zstard_->wait(0ms);
                    // Connected, and to zstard (not to whoever might have taken the port).
                    return exited.has_value() ||
                           (IgtlClient(port_, IgtlClient::Transport::Posix).connected() &&
                            slurp(log_).find(listening) != std::string::npos);
                },
                10s);
            if (up && !exited) {
                return;
            }
            if (exited && slurp(log_).find("already in use") != std::string::npos) {
                continue;  // another process took the port between the probe and zstard
            }
            FAIL() << "zstard did not start listening on port " << port_ << " (exit "
                   << exited.value_or(-1) << ")\n"
                   << slurp(log_);
        }
        FAIL() << "no free port after 5 attempts";
    }

    [[nodiscard]] std::unique_ptr<IgtlClient> connect() const {
        auto c = std::make_unique<IgtlClient>(port_);  // the library's igtl::ClientSocket
        EXPECT_TRUE(c->connected());
        return c;
    }

    [[nodiscard]] std::unique_ptr<Process> start_fake(const std::vector<std::string>& args,
                                                      const std::string& output) const {
        std::vector<std::string> argv{ZSTAR_FAKE_EXE, "--link", link_};
        argv.insert(argv.end(), args.begin(), args.end());
        auto fake = std::make_unique<Process>(argv, output);
        EXPECT_TRUE(test::wait_until([&] { return ::access(link_.c_str(), F_OK) == 0; }, 5s))
            << slurp(output);
        return fake;
    }

    /// Reads STATUS messages until one with `code`; every code seen on the way is appended to
    /// `seen`. Other messages are skipped.
    static std::optional<test::StatusBody> status_with(IgtlClient& c,
                                                       int code,
                                                       std::chrono::milliseconds timeout,
                                                       std::vector<int>& seen) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (std::chrono::steady_clock::now() < deadline) {
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
                deadline - std::chrono::steady_clock::now());
            auto m = c.next_of("STATUS", left);
            if (!m) {
                return std::nullopt;
            }
            EXPECT_EQ(m->device, "zstard");
            EXPECT_NEAR(m->timestamp, wall_now(), 5.0);
            auto s = test::decode_status(*m);
            if (!s) {
                ADD_FAILURE() << "STATUS the library cannot unpack";
                return std::nullopt;
            }
            seen.push_back(s->code);
            if (s->code == code) {
                return s;
            }
        }
        return std::nullopt;
    }

    test::TempDir dir_;
    std::string socket_;
    std::string log_;
    std::string link_;
    std::uint16_t port_ = 0;
    std::unique_ptr<Process> zstard_;
};

// (a) During each stroke TRANSFORMs of the live position; at its end the final TRANSFORM (the
// STROKE's displacement in mm) right before a STRING carrying the STROKE line that a Unix-socket
// client gets too.
TEST_F(IgtlZstardTest, StrokesArriveAsTransformsThenTheFinalTransformAndTheStrokeString) {
    ASSERT_NO_FATAL_FAILURE(start_zstard({"--simulate"}));
    StrokeCollector unix_client(socket_);
    ASSERT_TRUE(test::wait_until([&] { return unix_client.watching(); }, 5s))
        << unix_client.error() << slurp(log_);
    auto igtl = connect();

    struct Received {
        IgtlMessage message;
        Matrix matrix{};
    };
    struct Stroke {
        json line;
        Matrix final_matrix{};
        double final_ts = 0;
        double string_ts = 0;
        std::size_t live = 0;
    };
    std::vector<Stroke> strokes;
    std::vector<Received> since_string;  // TRANSFORMs since the last STRING
    std::optional<double> previous_final_ts;
    std::string last_type;
    MessageTrace trace;  // printed if anything below fails
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (strokes.size() < 3 && std::chrono::steady_clock::now() < deadline) {
        auto m = igtl->next(1s);
        if (!m) {
            continue;
        }
        trace.add(*m);
        const std::string type = m->type;
        if (type == "TRANSFORM") {
            EXPECT_EQ(m->device, "Pointer0ToReference");
            EXPECT_NEAR(m->timestamp, wall_now(), 5.0) << "not wall-clock seconds";
            auto matrix = test::decode_transform(*m);
            ASSERT_TRUE(matrix.has_value()) << "TRANSFORM the library cannot unpack";
            EXPECT_TRUE(is_rigid(*matrix));
            since_string.push_back(Received{std::move(*m), *matrix});
        } else if (type == "STRING") {
            EXPECT_EQ(m->device, "Pointer0Stroke");
            auto body = test::decode_string(*m);
            ASSERT_TRUE(body.has_value()) << "STRING the library cannot unpack";
            EXPECT_EQ(body->encoding, 3U) << "US-ASCII";
            const auto line = json::parse(body->text, nullptr, false);
            ASSERT_FALSE(line.is_discarded()) << body->text;
            EXPECT_EQ(line.value("class", ""), "STROKE");
            EXPECT_FALSE(line.contains("path"));
            ASSERT_EQ(last_type, "TRANSFORM")
                << "the STRING must follow the stroke's final TRANSFORM";
            ASSERT_FALSE(since_string.empty());
            const Received& final_transform = since_string.back();
            // Live ones: those since the last STRING, without the final one and without the held
            // pose of the previous stroke re-sent between strokes (it keeps its time stamp).
            // Every live position goes out (rate 0): one per 120 Hz sample, none missing.
            std::size_t live = 0;
            std::optional<double> previous_live_ts;
            for (std::size_t i = 0; i + 1 < since_string.size(); ++i) {
                const double ts = since_string[i].message.timestamp;
                if (previous_final_ts && ts == *previous_final_ts) {
                    continue;
                }
                ++live;
                EXPECT_LE(ts, final_transform.message.timestamp + 1e-6);
                if (previous_live_ts) {
                    EXPECT_GT(ts, *previous_live_ts) << "time went back";
                    EXPECT_LT(ts - *previous_live_ts, 0.009) << "a live TRANSFORM is missing";
                }
                previous_live_ts = ts;
            }
            // The final pose carries the rest tilt of the stroke: that of its live poses.
            if (since_string.size() >= 2) {
                const Matrix& last_live = since_string[since_string.size() - 2].matrix;
                for (std::size_t r = 0; r < 3; ++r) {
                    for (std::size_t c = 0; c < 3; ++c) {
                        EXPECT_NEAR(final_transform.matrix[r][c], last_live[r][c], 1e-6);
                    }
                }
            }
            EXPECT_DOUBLE_EQ(m->timestamp, final_transform.message.timestamp);
            // A stroke counts once the client saw it from its start (it connects before the
            // first press, so this is the first one unless the machine is very slow).
            if (live >= 10) {
                strokes.push_back(Stroke{line,
                                         final_transform.matrix,
                                         final_transform.message.timestamp,
                                         m->timestamp,
                                         live});
            }
            previous_final_ts = final_transform.message.timestamp;
            since_string.clear();
        }
        last_type = type;
    }
    ASSERT_EQ(strokes.size(), 3U) << "strokes seen over OpenIGTLink in 30 s\n" << slurp(log_);

    // The same strokes on the Unix socket: identical lines.
    std::map<int, json> lines;
    EXPECT_TRUE(test::wait_until(
        [&] {
            lines = unix_client.strokes();
            return std::all_of(strokes.begin(), strokes.end(), [&](const Stroke& s) {
                return lines.count(s.line["stroke"].get<int>()) != 0;
            });
        },
        5s))
        << unix_client.error();
    for (const Stroke& s : strokes) {
        SCOPED_TRACE("stroke " + s.line.dump());
        const int number = s.line["stroke"].get<int>();
        ASSERT_EQ(lines.count(number), 1U);
        const json& line = lines.at(number);
        EXPECT_EQ(s.line, line) << "the STRING carries the Unix-socket STROKE line";
        EXPECT_EQ(s.line["sensor"], 0);
        const auto d = line["displacement"].get<std::vector<double>>();
        ASSERT_EQ(d.size(), 3U);
        for (std::size_t i = 0; i < 3; ++i) {
            EXPECT_NEAR(s.final_matrix[i][3], d[i] * 1000.0, 0.01) << "translation " << i << ", mm";
        }
        // The replica preset draws ~3 cm strokes: a sanity bound on the units (mm, not m).
        EXPECT_GT(std::hypot(s.final_matrix[0][3], s.final_matrix[1][3]), 10.0);
        EXPECT_LT(std::hypot(s.final_matrix[0][3], s.final_matrix[1][3]), 60.0);
        EXPECT_GE(s.live, 10U);
    }
}

// (b) STATUS follows the receiver: OK while streaming, TIME_OUT while it stalls, NOT_PRESENT when
// it is gone, NOT_READY while a new one handshakes, OK again, SHUT_DOWN when zstard stops.
TEST_F(IgtlZstardTest, StatusFollowsTheReceiverThroughStallUnplugAndReplug) {
    ASSERT_NO_FATAL_FAILURE(start_zstard({"--device", link_}));
    auto igtl = connect();
    std::vector<int> seen;
    // No receiver yet: the state a late client gets at once.
    ASSERT_TRUE(status_with(*igtl, kStatusNotPresent, 2s, seen).has_value()) << slurp(log_);

    const std::string fake_log = dir_.file("fake1.log");
    auto fake = start_fake({"--simulate", "--stall-after", "2", "--stall-for", "0.8"}, fake_log);
    ASSERT_TRUE(status_with(*igtl, kStatusOk, 5s, seen).has_value())
        << slurp(log_) << slurp(fake_log);
    EXPECT_NE(std::find(seen.begin(), seen.end(), kStatusNotReady), seen.end())
        << "NOT_READY while handshaking";

    // The stick goes silent, then resumes.
    seen.clear();
    const auto timeout = status_with(*igtl, kStatusTimeOut, 5s, seen);
    ASSERT_TRUE(timeout.has_value()) << slurp(log_);
    EXPECT_EQ(timeout->error_name, "TIME_OUT");
    ASSERT_TRUE(status_with(*igtl, kStatusOk, 5s, seen).has_value()) << slurp(log_);

    // Unplugged (the fake exits, its pty closes).
    fake->signal(SIGTERM);
    EXPECT_EQ(fake->wait(5s), 0);
    seen.clear();
    const auto absent = status_with(*igtl, kStatusNotPresent, 5s, seen);
    ASSERT_TRUE(absent.has_value()) << slurp(log_);
    EXPECT_EQ(absent->error_name, "NOT_PRESENT");

    // A new stick on the same link: handshake, then streaming.
    seen.clear();
    fake = start_fake({"--simulate"}, dir_.file("fake2.log"));
    ASSERT_TRUE(status_with(*igtl, kStatusOk, 10s, seen).has_value()) << slurp(log_);
    EXPECT_NE(std::find(seen.begin(), seen.end(), kStatusNotReady), seen.end());

    // A client that connects now gets the current state first.
    auto late = connect();
    auto first = late->next(2s);
    ASSERT_TRUE(first.has_value());
    ASSERT_EQ(first->type, "STATUS");
    EXPECT_EQ(test::decode_status(*first).value_or(test::StatusBody{}).code, kStatusOk);

    // zstard stops: SHUT_DOWN, then the connection closes.
    zstard_->signal(SIGTERM);
    seen.clear();
    EXPECT_TRUE(status_with(*igtl, kStatusShutDown, 3s, seen).has_value());
    EXPECT_TRUE(igtl->wait_closed(3s));
    EXPECT_EQ(zstard_->wait(3s), 0) << slurp(log_);
}

// (c) Debian's example client (openigtlink-examples, Receiver/ReceiveClient.cxx) against zstard.
TEST_F(IgtlZstardTest, DebiansExampleReceiveClientPrintsTransformsAndStrings) {
#ifndef ZSTAR_IGTL_RECEIVE_CLIENT_EXE
    GTEST_SKIP() << "openigtlink-examples is not installed: ReceiveClient was not built";
#else
    ASSERT_NO_FATAL_FAILURE(start_zstard({"--simulate"}));
    const std::string output = dir_.file("receive_client.out");
    Process client({ZSTAR_IGTL_RECEIVE_CLIENT_EXE, "127.0.0.1", std::to_string(port_)}, output);
    ASSERT_TRUE(client.started());
    // It loops forever: read its output until a STRING block has been printed, then kill it.
    std::string text;
    const auto deadline = std::chrono::steady_clock::now() + 15s;
    while (std::chrono::steady_clock::now() < deadline) {
        text = slurp(output);
        if (text.find("Receiving STRING data type.") != std::string::npos &&
            text.find("\nTime stamp", text.find("Receiving STRING data type.")) !=
                std::string::npos) {
            break;
        }
        ASSERT_FALSE(client.wait(20ms).has_value()) << "ReceiveClient exited:\n" << text;
    }
    EXPECT_FALSE(client.wait(0ms).has_value()) << "ReceiveClient exited:\n" << text;
    client.signal(SIGKILL);
    static_cast<void>(client.wait(2s));
    text = slurp(output);
    EXPECT_NE(text.find("Receiving STATUS data type."), std::string::npos) << text;
    EXPECT_NE(text.find("Receiving TRANSFORM data type."), std::string::npos) << text;
    const auto string_at = text.find("Receiving STRING data type.");
    ASSERT_NE(string_at, std::string::npos) << text;
    // "Encoding: 3; String: {...}": the STROKE line, as the example prints it.
    const auto body_at = text.find("String: ", string_at);
    ASSERT_NE(body_at, std::string::npos) << text;
    const auto end = text.find('\n', body_at);
    const auto line = json::parse(text.substr(body_at + 8, end - body_at - 8), nullptr, false);
    ASSERT_FALSE(line.is_discarded()) << text.substr(body_at, end - body_at);
    EXPECT_EQ(line.value("class", ""), "STROKE");
    EXPECT_NE(text.find("Encoding: 3;", string_at), std::string::npos);
    // zstard carries on after the client vanished.
    EXPECT_FALSE(zstard_->wait(0ms).has_value());
    EXPECT_TRUE(IgtlClient(port_).connected());
#endif
}

// (d) The requests a navigation client sends: GET_STATUS, GET_CAPABIL, GET_TRANS (one tool, an
// unknown name), STT_TDATA at 100 ms (RTS_TDATA then paced TDATA), STP_TDATA.
TEST_F(IgtlZstardTest, AnswersStatusCapabilityTransformAndTrackingDataRequests) {
    ASSERT_NO_FATAL_FAILURE(start_zstard({"--simulate"}));
    auto igtl = connect();
    auto initial = igtl->next(2s);
    ASSERT_TRUE(initial.has_value());
    ASSERT_EQ(initial->type, "STATUS") << "a new client gets the state first";

    // GET_STATUS: the current state (whatever it is by now).
    ASSERT_TRUE(igtl->send(test::get_status_request()));
    auto status = igtl->next_of("STATUS", 2s);
    ASSERT_TRUE(status.has_value());
    EXPECT_EQ(status->device, "zstard");
    const auto s = test::decode_status(*status);
    ASSERT_TRUE(s.has_value());
    EXPECT_TRUE(s->code == kStatusOk || s->code == kStatusNotReady || s->code == kStatusNotPresent)
        << s->code;

    // GET_CAPABIL: the types zstard sends and answers.
    ASSERT_TRUE(igtl->send(test::get_capability_request()));
    auto capability = igtl->next_of("CAPABILITY", 2s);
    ASSERT_TRUE(capability.has_value());
    const auto types = test::decode_capability(*capability);
    ASSERT_TRUE(types.has_value());
    for (const char* t : {"TRANSFORM",
                          "STRING",
                          "STATUS",
                          "TDATA",
                          "GET_STATUS",
                          "GET_TRANS",
                          "GET_CAPABIL",
                          "STT_TDATA",
                          "STP_TDATA"}) {
        EXPECT_NE(std::find(types->begin(), types->end(), t), types->end()) << t;
    }

    // GET_TRANS of a name zstard does not have: STATUS NOT_FOUND under that name.
    ASSERT_TRUE(igtl->send(test::get_transform_request("NoSuchTool")));
    auto not_found = igtl->next_of("STATUS", 2s);
    ASSERT_TRUE(not_found.has_value());
    EXPECT_EQ(not_found->device, "NoSuchTool");
    const auto nf = test::decode_status(*not_found);
    ASSERT_TRUE(nf.has_value());
    EXPECT_EQ(nf->code, kStatusNotFound);

    // GET_TRANS of the pointer, once it has a pose: the latest TRANSFORM, again. Five requests
    // give five copies of a TRANSFORM already received; unanswered, the once-a-second re-send
    // of the held pose would give at most two in the window.
    auto pose = igtl->next_of("TRANSFORM", 10s);
    ASSERT_TRUE(pose.has_value()) << slurp(log_);
    std::set<std::string> received{pose->bytes};
    const std::string get = test::get_transform_request("Pointer0ToReference");
    ASSERT_TRUE(igtl->send(get + get + get + get + get));
    std::size_t copies = 0;
    const auto window = std::chrono::steady_clock::now() + 1500ms;
    while (copies < 5 && std::chrono::steady_clock::now() < window) {
        auto m = igtl->next(50ms);
        if (m && m->type == "TRANSFORM") {
            EXPECT_EQ(m->device, "Pointer0ToReference");
            copies += received.count(m->bytes);
            received.insert(m->bytes);
        }
    }
    EXPECT_GE(copies, 5U);

    // STT_TDATA, 100 ms: RTS_TDATA (status 0), then TDATA no more often than that.
    ASSERT_TRUE(igtl->send(test::start_tdata_request(100)));
    std::vector<IgtlMessage> tdata;
    bool rts = false;
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    while (tdata.size() < 8 && std::chrono::steady_clock::now() < deadline) {
        auto m = igtl->next(1s);
        if (!m) {
            continue;
        }
        if (m->type == "RTS_TDATA") {
            EXPECT_TRUE(tdata.empty()) << "RTS_TDATA comes first";
            EXPECT_EQ(test::decode_rts_tdata(*m), std::optional<int>(0));
            rts = true;
        } else if (m->type == "TDATA") {
            EXPECT_TRUE(rts) << "TDATA before RTS_TDATA";
            tdata.push_back(std::move(*m));
        }
    }
    ASSERT_TRUE(rts);
    ASSERT_GE(tdata.size(), 8U) << slurp(log_);
    for (std::size_t i = 0; i < tdata.size(); ++i) {
        const auto elements = test::decode_tdata(tdata[i]);
        ASSERT_TRUE(elements.has_value()) << "TDATA the library cannot unpack";
        ASSERT_EQ(elements->size(), 1U);
        EXPECT_EQ(elements->front().name, "Pointer0ToReference");
        EXPECT_EQ(elements->front().type, ::igtl::TrackingDataElement::TYPE_6D);
        EXPECT_TRUE(is_rigid(elements->front().matrix));
        EXPECT_NEAR(tdata[i].timestamp, wall_now(), 5.0);
        if (i > 0) {
            // Paced at 100 ms by the server. Arrival times carry this client's scheduling
            // jitter, time stamps zstard's (a backlog of frames handled at once): on a loaded
            // machine one of them may bunch up, not both. Unpaced, both would be 8.3 ms.
            const auto arrival = tdata[i].received - tdata[i - 1].received;
            const double stamped = tdata[i].timestamp - tdata[i - 1].timestamp;
            EXPECT_TRUE(arrival >= 70ms || stamped >= 0.070)
                << "TDATA " << i << ": " << std::chrono::duration<double>(arrival).count()
                << " s after the previous one, time stamp " << stamped << " s later";
        }
    }

    // STP_TDATA: RTS_TDATA, and no TDATA after it while poses keep coming.
    ASSERT_TRUE(igtl->send(test::stop_tdata_request()));
    ASSERT_TRUE(igtl->next_of("RTS_TDATA", 2s).has_value());
    std::size_t transforms = 0;
    std::size_t late_tdata = 0;
    const auto after = std::chrono::steady_clock::now() + 10s;
    while (transforms < 30 && std::chrono::steady_clock::now() < after) {
        if (auto m = igtl->next(1s)) {
            transforms += m->type == "TRANSFORM" ? 1U : 0U;
            late_tdata += m->type == "TDATA" ? 1U : 0U;
        }
    }
    EXPECT_GE(transforms, 30U);
    EXPECT_EQ(late_tdata, 0U);
}

// systemd's socket "igtl" (zstard-igtl.socket): the listening TCP socket is inherited, and the
// first OpenIGTLink client starts zstard.
TEST_F(IgtlZstardTest, SocketActivationOfTheIgtlSocket) {
    if (std::system("command -v systemd-socket-activate >/dev/null 2>&1") != 0) {
        GTEST_SKIP() << "systemd-socket-activate is not installed";
    }
    for (int attempt = 0; attempt < 5; ++attempt) {
        port_ = test::free_tcp_port();
        Process activator({"systemd-socket-activate",
                           "-l",
                           socket_,
                           "-l",
                           "127.0.0.1:" + std::to_string(port_),
                           "--fdname=clients:igtl",
                           ZSTARD_EXE,
                           "--simulate",
                           "--socket",
                           dir_.file("unused.sock")},
                          log_);
        // The first connection that succeeds starts zstard.
        std::optional<int> exited;
        std::unique_ptr<IgtlClient> client;
        ASSERT_TRUE(test::wait_until(
            [&] {
                exited = activator.wait(0ms);
                if (exited) {
                    return true;
                }
                client = std::make_unique<IgtlClient>(port_);
                return client->connected();
            },
            5s))
            << slurp(log_);
        if (exited) {
            ASSERT_NE(slurp(log_).find("in use"), std::string::npos) << slurp(log_);
            continue;  // the port was taken meanwhile
        }
        std::vector<int> seen;
        EXPECT_TRUE(status_with(*client, kStatusOk, 10s, seen).has_value()) << slurp(log_);
        EXPECT_TRUE(client->next_of("TRANSFORM", 10s).has_value()) << slurp(log_);
        EXPECT_NE(slurp(log_).find("(socket activation)"), std::string::npos) << slurp(log_);
        activator.signal(SIGTERM);
        EXPECT_TRUE(activator.wait(3s).has_value());
        return;
    }
    FAIL() << "no free port after 5 attempts";
}

}  // namespace
}  // namespace zstar
