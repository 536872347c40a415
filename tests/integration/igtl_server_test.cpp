// IgtlServer in process on real TCP sockets: the server runs on its own io_context thread (every
// call into it is posted there), clients are blocking sockets in the test thread or their own
// threads, decoding with Debian's OpenIGTLink library. Listening (inherited socket, configured
// port), fan-out, requests, hostile input, a client that never reads, the client limit,
// connection churn, and message order.
#include "igtl_server.hpp"

#include <algorithm>
#include <atomic>
#include <cstring>
#include <future>
#include <numbers>
#include <random>
#include <thread>

#include <unistd.h>

#include <gtest/gtest.h>

#include "igtl_client.hpp"
#include "test_util.hpp"

namespace zstar::daemon {
namespace {

namespace asio = boost::asio;
using namespace std::chrono_literals;
using test::IgtlClient;
using test::IgtlMessage;
using Transport = test::IgtlClient::Transport;

constexpr const char* kTool = "Pointer0ToReference";

igtl::Timestamp now_ts() {
    return igtl::to_timestamp(
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());
}

/// A pose whose translation encodes `x` (mm): (x, 2x, -x), rotated 30 degrees about z.
igtl::Pose pose_at(double x) {
    igtl::Pose p;
    const double c = std::cos(std::numbers::pi / 6);
    const double s = std::sin(std::numbers::pi / 6);
    p.rotation = {{{c, -s, 0}, {s, c, 0}, {0, 0, 1}}};
    p.translation_mm = {x, 2 * x, -x};
    return p;
}

/// The x of pose_at(x) carried by a TRANSFORM (or nullopt).
std::optional<double> x_of(const IgtlMessage& m) {
    if (m.type != "TRANSFORM") {
        return std::nullopt;
    }
    const auto matrix = test::decode_transform(m);
    if (!matrix) {
        ADD_FAILURE() << "TRANSFORM the library cannot unpack";
        return std::nullopt;
    }
    return (*matrix)[0][3];
}

std::string text_of(const IgtlMessage& m) {
    const auto body = test::decode_string(m);
    EXPECT_TRUE(body.has_value()) << "STRING the library cannot unpack";
    return body ? body->text : "";
}

class IgtlServerTest : public ::testing::Test {
protected:
    void TearDown() override { stop(); }

    /// Starts the server on its own thread. Without a port, on a socket the test bound to port
    /// 0 and hands over like systemd does (IgtlServerOptions::listen_fd).
    void start(IgtlServerOptions options = {}) {
        if (options.port == 0 && options.listen_fd < 0) {
            std::uint16_t port = 0;
            options.listen_fd = test::listening_tcp_socket(port);
            ASSERT_GE(options.listen_fd, 0);
        }
        server_ = std::make_unique<IgtlServer>(io_.get_executor(), options);
        server_->start();
        port_ = server_->bound_port();
        ASSERT_NE(port_, 0);
        thread_ = std::thread([this] {
            auto guard = asio::make_work_guard(io_);
            io_.run();
        });
    }
    void stop() {
        if (thread_.joinable()) {
            asio::post(io_, [this] { io_.stop(); });
            thread_.join();
        }
        server_.reset();
    }

    /// Runs `f` on the server's thread and returns its result.
    template <typename F>
    auto on_server(F f) {
        // The handler owns the task: it may still be returning from it when get() wakes up.
        auto task = std::make_shared<std::packaged_task<std::invoke_result_t<F&>()>>(std::move(f));
        auto result = task->get_future();
        asio::post(io_, [task] { (*task)(); });
        return result.get();
    }
    IgtlServerStats stats() {
        return on_server([this] { return server_->stats(); });
    }
    std::size_t clients() {
        return on_server([this] { return server_->client_count(); });
    }
    bool wait_for_clients(std::size_t n, std::chrono::milliseconds timeout = 5s) {
        return test::wait_until([&] { return clients() == n; }, timeout);
    }
    void publish_pose(double x, unsigned tool = 0, const std::string& name = kTool) {
        on_server([&] { server_->publish_pose(tool, name, pose_at(x), now_ts()); });
    }
    void publish_string(const std::string& text, const std::string& name = "Pointer0Stroke") {
        on_server([&] { server_->publish_string(name, text, now_ts()); });
    }

    /// A connected client whose first message (the server's state) has been read.
    std::unique_ptr<IgtlClient> client(Transport transport = Transport::Posix, int rcvbuf = 0) {
        auto c = std::make_unique<IgtlClient>(port_, transport, rcvbuf);
        EXPECT_TRUE(c->connected());
        auto first = c->next(2s);
        EXPECT_TRUE(first.has_value());
        if (first) {
            EXPECT_EQ(first->type, "STATUS");
        }
        return c;
    }

    /// A bystander is still served: it gets a newly published pose.
    void expect_served(IgtlClient& c) {
        static double x = 1000;
        x += 1;
        publish_pose(x);
        // (A pose held from before may come first: a new client gets it at once.)
        std::optional<double> got;
        const auto deadline = std::chrono::steady_clock::now() + 2s;
        while (got != x && std::chrono::steady_clock::now() < deadline) {
            if (auto m = c.next_of("TRANSFORM", 100ms)) {
                got = x_of(*m);
            }
        }
        EXPECT_EQ(got, std::optional<double>(x)) << "the bystander did not get the new pose";
    }

    asio::io_context io_;
    std::unique_ptr<IgtlServer> server_;
    std::thread thread_;
    std::uint16_t port_ = 0;
};

// --- listening
// -------------------------------------------------------------------------------------

TEST_F(IgtlServerTest, ServesOnAnInheritedListeningSocket) {
    std::uint16_t port = 0;
    IgtlServerOptions options;
    options.listen_fd = test::listening_tcp_socket(port);
    ASSERT_GE(options.listen_fd, 0);
    ASSERT_NO_FATAL_FAILURE(start(options));
    EXPECT_EQ(port_, port);
    // A library client: the state first (nothing measured yet: NOT_READY).
    IgtlClient c(port_, Transport::Library);
    ASSERT_TRUE(c.connected());
    auto first = c.next(2s);
    ASSERT_TRUE(first.has_value());
    EXPECT_EQ(first->type, "STATUS");
    EXPECT_EQ(first->device, "zstard");
    EXPECT_EQ(test::decode_status(*first).value_or(test::StatusBody{}).code, 13);
    EXPECT_EQ(stats().accepted, 1U);
}

TEST_F(IgtlServerTest, ServesOnAConfiguredPortAndReportsWhatItCannotUse) {
    IgtlServerOptions options;
    for (int attempt = 0; attempt < 5 && !server_; ++attempt) {
        options.port = test::free_tcp_port();
        try {
            start(options);
        } catch (const std::system_error& e) {
            server_.reset();
            ASSERT_EQ(e.code(), std::errc::address_in_use) << e.what();  // taken meanwhile: retry
        }
    }
    ASSERT_TRUE(server_);
    EXPECT_EQ(port_, options.port);
    auto c = client(Transport::Library);

    asio::io_context other;
    {
        // The same port again: an error naming address and port.
        IgtlServer second(other.get_executor(), options);
        try {
            second.start();
            ADD_FAILURE() << "a second server listened on the same port";
        } catch (const std::system_error& e) {
            EXPECT_NE(std::string(e.what()).find("127.0.0.1:" + std::to_string(port_)),
                      std::string::npos)
                << e.what();
        }
    }
    {
        IgtlServerOptions bad;
        bad.port = 1;
        bad.bind_address = "localhost-ish";
        IgtlServer s(other.get_executor(), bad);
        EXPECT_THROW(s.start(), std::system_error);
    }
    {
        // An inherited descriptor that is no TCP socket.
        int pipe_fds[2];
        ASSERT_EQ(::pipe(pipe_fds), 0);
        IgtlServerOptions bad;
        bad.listen_fd = pipe_fds[0];
        IgtlServer s(other.get_executor(), bad);
        EXPECT_THROW(s.start(), std::system_error);
        ::close(pipe_fds[0]);
        ::close(pipe_fds[1]);
    }
    expect_served(*c);
}

// --- fan-out and requests
// --------------------------------------------------------------------------

TEST_F(IgtlServerTest, DeliversPosesStringsAndStatusToEveryClient) {
    ASSERT_NO_FATAL_FAILURE(start());
    std::vector<std::unique_ptr<IgtlClient>> cs;
    for (int i = 0; i < 3; ++i) {
        cs.push_back(client(Transport::Library));
    }
    ASSERT_TRUE(wait_for_clients(3));
    const igtl::Timestamp ts = igtl::to_timestamp(1.7e9 + 0.25);
    on_server([&] {
        server_->publish_pose(0, kTool, pose_at(12.5), ts);
        server_->publish_string("Pointer0Stroke", R"({"class":"STROKE","stroke":1})", ts);
        server_->publish_string("Pointer0Stroke", "d\xc3\xa9placement", ts);
        server_->publish_status(
            igtl::Status{igtl::StatusCode::NotPresent, "NOT_PRESENT", "no receiver"}, ts);
    });
    for (auto& c : cs) {
        auto t = c->next(2s);
        ASSERT_TRUE(t.has_value());
        ASSERT_EQ(t->type, "TRANSFORM");
        EXPECT_EQ(t->device, kTool);
        EXPECT_NEAR(t->timestamp, 1.7e9 + 0.25, 1e-6);
        const auto m = test::decode_transform(*t);
        ASSERT_TRUE(m.has_value());
        const igtl::Pose p = pose_at(12.5);
        for (std::size_t r = 0; r < 3; ++r) {
            for (std::size_t col = 0; col < 3; ++col) {
                EXPECT_NEAR((*m)[r][col], p.rotation[r][col], 1e-6);
            }
            EXPECT_NEAR((*m)[r][3], p.translation_mm[r], 1e-5);
        }
        auto ascii = c->next(2s);
        ASSERT_TRUE(ascii.has_value());
        ASSERT_EQ(ascii->type, "STRING");
        EXPECT_EQ(ascii->device, "Pointer0Stroke");
        const auto a = test::decode_string(*ascii);
        ASSERT_TRUE(a.has_value());
        EXPECT_EQ(a->encoding, 3U);
        EXPECT_EQ(a->text, R"({"class":"STROKE","stroke":1})");
        auto utf8 = c->next(2s);
        ASSERT_TRUE(utf8.has_value());
        const auto u = test::decode_string(*utf8);
        ASSERT_TRUE(u.has_value());
        EXPECT_EQ(u->encoding, 106U);
        EXPECT_EQ(u->text, "d\xc3\xa9placement");
        auto status = c->next(2s);
        ASSERT_TRUE(status.has_value());
        ASSERT_EQ(status->type, "STATUS");
        const auto s = test::decode_status(*status);
        ASSERT_TRUE(s.has_value());
        EXPECT_EQ(s->code, 16);
        EXPECT_EQ(s->error_name, "NOT_PRESENT");
        EXPECT_EQ(s->text, "no receiver");
    }
    // A client that connects later gets the state, then every held pose, in tool order.
    on_server([&] { server_->publish_pose(3, "Pointer3ToReference", pose_at(7), ts); });
    IgtlClient late(port_, Transport::Library);
    std::vector<std::string> got;
    for (int i = 0; i < 3; ++i) {
        auto m = late.next(2s);
        ASSERT_TRUE(m.has_value());
        got.push_back(m->type + " " + m->device);
    }
    EXPECT_EQ(
        got,
        (std::vector<std::string>{
            "STATUS zstard", "TRANSFORM Pointer0ToReference", "TRANSFORM Pointer3ToReference"}));
    EXPECT_EQ(stats().disconnected_overflow + stats().disconnected_bad, 0U);
}

TEST_F(IgtlServerTest, AnswersRequests) {
    ASSERT_NO_FATAL_FAILURE(start());
    auto c = client(Transport::Library);
    // Before any pose: GET_TRANS finds nothing.
    ASSERT_TRUE(c->send(test::get_transform_request(kTool)));
    auto nf = c->next(2s);
    ASSERT_TRUE(nf.has_value());
    ASSERT_EQ(nf->type, "STATUS");
    EXPECT_EQ(nf->device, kTool);
    EXPECT_EQ(test::decode_status(*nf).value_or(test::StatusBody{}).code, 4);

    publish_pose(1, 0);
    publish_pose(2, 5, "Pointer5ToReference");
    ASSERT_EQ(x_of(c->next(2s).value_or(IgtlMessage{})), std::optional<double>(1));
    ASSERT_EQ(x_of(c->next(2s).value_or(IgtlMessage{})), std::optional<double>(2));

    // GET_TRANS with no name: every tool; with a name: that one.
    ASSERT_TRUE(c->send(test::get_transform_request("")));
    ASSERT_TRUE(c->send(test::get_transform_request("Pointer5ToReference")));
    std::vector<std::string> devices;
    for (int i = 0; i < 3; ++i) {
        auto m = c->next(2s);
        ASSERT_TRUE(m.has_value());
        ASSERT_EQ(m->type, "TRANSFORM");
        devices.push_back(m->device);
    }
    EXPECT_EQ(devices,
              (std::vector<std::string>{kTool, "Pointer5ToReference", "Pointer5ToReference"}));

    ASSERT_TRUE(c->send(test::get_status_request()));
    auto status = c->next(2s);
    ASSERT_TRUE(status.has_value());
    EXPECT_EQ(status->type, "STATUS");

    ASSERT_TRUE(c->send(test::get_capability_request()));
    auto capability = c->next(2s);
    ASSERT_TRUE(capability.has_value());
    ASSERT_EQ(capability->type, "CAPABILITY");
    EXPECT_EQ(test::decode_capability(*capability), std::optional(igtl::server_capabilities()));

    // STT_TDATA: RTS_TDATA, then TDATA with every tool at once; poses then bring TDATA.
    ASSERT_TRUE(c->send(test::start_tdata_request(0)));
    auto rts = c->next(2s);
    ASSERT_TRUE(rts.has_value());
    ASSERT_EQ(rts->type, "RTS_TDATA");
    EXPECT_EQ(test::decode_rts_tdata(*rts), std::optional<int>(0));
    auto tdata = c->next(2s);
    ASSERT_TRUE(tdata.has_value());
    ASSERT_EQ(tdata->type, "TDATA");
    const auto elements = test::decode_tdata(*tdata);
    ASSERT_TRUE(elements.has_value());
    ASSERT_EQ(elements->size(), 2U);
    EXPECT_EQ((*elements)[0].name, kTool);
    EXPECT_EQ((*elements)[1].name, "Pointer5ToReference");
    EXPECT_NEAR((*elements)[1].matrix[1][3], 4.0, 1e-6);
    publish_pose(3);
    auto t = c->next(2s);
    ASSERT_TRUE(t.has_value());
    EXPECT_EQ(t->type, "TRANSFORM");
    auto td = c->next(2s);
    ASSERT_TRUE(td.has_value());
    ASSERT_EQ(td->type, "TDATA");
    EXPECT_NEAR(
        test::decode_tdata(*td).value_or(std::vector<test::TdataElement>(1))[0].matrix[0][3],
        3.0,
        1e-6);

    // STP_TDATA: RTS_TDATA, and poses bring TRANSFORMs only.
    ASSERT_TRUE(c->send(test::stop_tdata_request()));
    auto stop_rts = c->next(2s);
    ASSERT_TRUE(stop_rts.has_value());
    EXPECT_EQ(stop_rts->type, "RTS_TDATA");
    publish_pose(4);
    publish_pose(5);
    ASSERT_TRUE(c->send(test::get_status_request()));
    std::vector<std::string> types;
    for (int i = 0; i < 3; ++i) {
        auto m = c->next(2s);
        ASSERT_TRUE(m.has_value());
        types.push_back(m->type);
    }
    EXPECT_EQ(types, (std::vector<std::string>{"TRANSFORM", "TRANSFORM", "STATUS"}));
    EXPECT_EQ(stats().requests, 8U);
}

// --- hostile clients
// -------------------------------------------------------------------------------

TEST_F(IgtlServerTest, BodySizeOfTwoToTheSixtyThirdDisconnectsOnlyThatClient) {
    ASSERT_NO_FATAL_FAILURE(start());
    auto bystander = client();
    auto hostile = client();
    ASSERT_TRUE(hostile->send(test::raw_header(1, "IMAGE", "x", 1ULL << 63, 0)));
    EXPECT_TRUE(hostile->wait_closed(2s));
    ASSERT_TRUE(wait_for_clients(1));
    EXPECT_EQ(stats().disconnected_bad, 1U);
    expect_served(*bystander);
}

TEST_F(IgtlServerTest, SttTdataWithAWrongCrcIsIgnoredAndTheClientStillAnswered) {
    ASSERT_NO_FATAL_FAILURE(start());
    auto c = client();
    std::string stt = test::start_tdata_request(0);
    ASSERT_GT(stt.size(), 58U);
    stt[57] = static_cast<char>(stt[57] ^ 0x5A);  // the CRC's last byte
    ASSERT_TRUE(c->send(stt + test::get_status_request()));
    auto answer = c->next(2s);
    ASSERT_TRUE(answer.has_value());
    EXPECT_EQ(answer->type, "STATUS") << "the bad STT_TDATA must not be answered";
    EXPECT_EQ(stats().bad_messages, 1U);
    // Tracking was not started: a pose brings a TRANSFORM and no TDATA.
    publish_pose(1);
    ASSERT_TRUE(c->send(test::get_status_request()));
    auto t = c->next(2s);
    ASSERT_TRUE(t.has_value());
    EXPECT_EQ(t->type, "TRANSFORM");
    auto s = c->next(2s);
    ASSERT_TRUE(s.has_value());
    EXPECT_EQ(s->type, "STATUS");
    EXPECT_EQ(clients(), 1U);
    EXPECT_EQ(stats().disconnected_bad, 0U);
}

TEST_F(IgtlServerTest, TooManyBadMessagesDisconnect) {
    IgtlServerOptions options;
    options.max_bad_messages = 4;
    ASSERT_NO_FATAL_FAILURE(start(options));
    auto bystander = client();
    auto c = client();
    std::string stt = test::start_tdata_request(0);
    stt[57] = static_cast<char>(stt[57] ^ 0x01);
    ASSERT_TRUE(c->send(stt + stt + stt + test::get_status_request()));
    auto answer = c->next(2s);
    ASSERT_TRUE(answer.has_value()) << "three bad messages are still tolerated";
    EXPECT_EQ(answer->type, "STATUS");
    ASSERT_TRUE(c->send(stt + test::get_status_request()));
    EXPECT_TRUE(c->wait_closed(2s));
    const IgtlServerStats s = stats();
    EXPECT_EQ(s.bad_messages, 4U);
    EXPECT_EQ(s.disconnected_bad, 1U);
    EXPECT_EQ(s.requests, 1U) << "nothing is answered after the fourth";
    expect_served(*bystander);
}

TEST_F(IgtlServerTest, TruncatedHeaderThenCloseBreaksNothing) {
    ASSERT_NO_FATAL_FAILURE(start());
    auto bystander = client();
    {
        auto c = client();
        ASSERT_TRUE(wait_for_clients(2));
        ASSERT_TRUE(c->send(test::get_status_request().substr(0, 30)));
    }
    ASSERT_TRUE(wait_for_clients(1));
    EXPECT_EQ(stats().disconnected_bad, 0U);
    expect_served(*bystander);
    // And one that stops in the middle of a body.
    {
        auto c = client();
        const std::string stt = test::start_tdata_request(100);
        ASSERT_TRUE(c->send(stt.substr(0, stt.size() - 3)));
        ASSERT_TRUE(wait_for_clients(2));
    }
    ASSERT_TRUE(wait_for_clients(1));
    expect_served(*bystander);
}

TEST_F(IgtlServerTest, AMegabyteOfRandomBytesDisconnectsThatClientOnly) {
    ASSERT_NO_FATAL_FAILURE(start());
    auto bystander = client();
    auto hostile = client();
    std::mt19937_64 random(42);
    std::string junk(1U << 20, '\0');
    for (auto& ch : junk) {
        ch = static_cast<char>(random() & 0xFFU);
    }
    static_cast<void>(hostile->send(junk));  // the server may close before it is all sent
    EXPECT_TRUE(hostile->wait_closed(3s));
    ASSERT_TRUE(wait_for_clients(1));
    EXPECT_EQ(stats().disconnected_bad, 1U);
    expect_served(*bystander);
}

TEST_F(IgtlServerTest, DeviceNameFillingItsFieldWithoutNulIsAnswered) {
    ASSERT_NO_FATAL_FAILURE(start());
    auto c = client(Transport::Library);
    const std::string name = "ABCDEFGHIJKLMNOPQRST";  // 20 bytes: no NUL in the field
    ASSERT_EQ(name.size(), 20U);
    const std::string request = test::raw_header(1, "GET_TRANS", name, 0, 0);
    ASSERT_TRUE(c->send(request));
    auto nf = c->next(2s);
    ASSERT_TRUE(nf.has_value());
    ASSERT_EQ(nf->type, "STATUS");
    EXPECT_EQ(nf->device, name);
    EXPECT_EQ(test::decode_status(*nf).value_or(test::StatusBody{}).code, 4);
    // With a tool of that name: its TRANSFORM.
    publish_pose(9, 1, name);
    auto broadcast = c->next(2s);
    ASSERT_TRUE(broadcast.has_value());
    ASSERT_TRUE(c->send(request));
    auto answer = c->next(2s);
    ASSERT_TRUE(answer.has_value());
    EXPECT_EQ(answer->type, "TRANSFORM");
    EXPECT_EQ(answer->device, name);
    EXPECT_EQ(x_of(*answer), std::optional<double>(9));
    EXPECT_EQ(stats().requests, 2U);
    EXPECT_EQ(stats().bad_messages, 0U);
}

TEST_F(IgtlServerTest, UnknownTypesWithABodyAreReadPast) {
    ASSERT_NO_FATAL_FAILURE(start());
    auto c = client();
    std::string image = test::raw_header(1, "IMAGE", "Image", 10000, 0);
    image.append(10000, '\x7f');
    const std::string empty = test::raw_header(2, "NO_SUCH_TYPE", "", 0, 0);
    ASSERT_TRUE(c->send(image + empty + test::get_status_request()));
    auto m = c->next(2s);
    ASSERT_TRUE(m.has_value());
    EXPECT_EQ(m->type, "STATUS");
    const IgtlServerStats s = stats();
    EXPECT_EQ(s.unknown_messages, 2U);
    EXPECT_EQ(s.bad_messages, 0U);
    EXPECT_EQ(s.requests, 1U);
    EXPECT_EQ(clients(), 1U);
}

TEST_F(IgtlServerTest, RequestFloodIsRateLimitedPerClientAndOthersAreServedMeanwhile) {
    IgtlServerOptions options;
    options.max_requests_per_s = 200;
    ASSERT_NO_FATAL_FAILURE(start(options));
    auto flooder = client();
    auto polite = client();
    auto watcher = client();
    constexpr int kFlood = 4000;
    constexpr int kPolite = 100;
    const std::string request = test::get_status_request();
    std::string burst;
    for (int i = 0; i < 100; ++i) {
        burst += request;
    }
    const auto t0 = std::chrono::steady_clock::now();
    std::thread flood([&] {
        // 4000 requests in 0.4 s: 10000/s.
        for (int i = 0; i < kFlood / 100; ++i) {
            static_cast<void>(flooder->send(burst));
            std::this_thread::sleep_until(t0 + (i + 1) * 10ms);
        }
    });
    // Meanwhile: another client's requests (within its own budget) and poses for a third.
    std::size_t answered = 0;
    std::size_t poses = 0;
    for (int i = 0; i < kPolite / 10; ++i) {
        for (int k = 0; k < 10; ++k) {
            ASSERT_TRUE(polite->send(request));
        }
        publish_pose(i);
        for (int k = 0; k < 10; ++k) {
            answered += polite->next_of("STATUS", 2s).has_value() ? 1U : 0U;
        }
        poses += watcher->next_of("TRANSFORM", 2s).has_value() ? 1U : 0U;
    }
    flood.join();
    EXPECT_EQ(answered, static_cast<std::size_t>(kPolite)) << "the polite client was starved";
    EXPECT_EQ(poses, static_cast<std::size_t>(kPolite / 10));
    // Every request was seen: answered or counted.
    ASSERT_TRUE(test::wait_until(
        [&] {
            const auto s = stats();
            return s.requests + s.requests_rate_limited == kFlood + kPolite;
        },
        5s))
        << stats().requests << " + " << stats().requests_rate_limited;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto s = stats();
    const auto flood_answered = static_cast<double>(s.requests - kPolite);
    EXPECT_GE(flood_answered, 200.0);                          // the burst allowance
    EXPECT_LE(flood_answered, 200.0 + 200.0 * elapsed + 5.0);  // then 200/s
    EXPECT_GT(s.requests_rate_limited, 3000U);
    // The flooder got exactly its answered requests (it stays connected).
    std::size_t got = 0;
    while (flooder->next_of("STATUS", 300ms)) {
        ++got;
    }
    EXPECT_EQ(static_cast<double>(got), flood_answered);
    EXPECT_EQ(clients(), 3U);
}

// --- slow clients
// ----------------------------------------------------------------------------------

// Poses at 120 Hz, four per 33 ms radio period as the daemon publishes them (one device read
// carries a frame of four samples). Readers get every one; a client that never reads costs only
// replaced or dropped TRANSFORMs, until reliable messages overflow its queue.
TEST_F(IgtlServerTest, AClientThatNeverReadsLosesOnlyTrackingUntilReliableMessagesOverflow) {
    IgtlServerOptions options;
    options.send_buffer_bytes = 4096;
    options.soft_queue_bytes = 4096;
    options.max_queue_bytes = 16 * 1024;
    ASSERT_NO_FATAL_FAILURE(start(options));
    auto stalled = client(Transport::Posix, 1024);
    constexpr int kPoses = 120;
    constexpr int kStrings = 40;
    const std::string text(1000, 's');

    // Readers on their own threads. The publisher waits for them after each frame and each
    // STRING, so that a loaded machine cannot make a reader fall behind: only the stalled
    // client ever has anything queued.
    struct Reader {
        std::vector<double> xs;
        std::vector<std::string> strings;
        std::atomic<int> poses{0};
        std::atomic<int> texts{0};
    };
    std::atomic<bool> give_up{false};
    auto read_all = [&](IgtlClient& c, Reader& r) {
        while ((r.poses < kPoses || r.texts < kStrings) && !give_up && !c.closed_by_peer()) {
            if (auto m = c.next(100ms)) {
                if (auto x = x_of(*m)) {
                    r.xs.push_back(*x);
                    ++r.poses;
                } else if (m->type == "STRING") {
                    r.strings.push_back(text_of(*m));
                    ++r.texts;
                }
            }
        }
    };
    std::vector<std::unique_ptr<IgtlClient>> readers;
    readers.push_back(client());
    readers.push_back(client());
    ASSERT_TRUE(wait_for_clients(3));
    std::vector<Reader> got(readers.size());
    std::vector<std::thread> threads;
    for (std::size_t i = 0; i < readers.size(); ++i) {
        threads.emplace_back([&, i] { read_all(*readers[i], got[i]); });
    }
    auto readers_have = [&](int poses, int texts) {
        return test::wait_until(
            [&] {
                return std::all_of(got.begin(), got.end(), [&](const Reader& r) {
                    return r.poses >= poses && r.texts >= texts;
                });
            },
            5s);
    };
    const auto t0 = std::chrono::steady_clock::now();
    bool kept_up = true;
    for (int frame = 0; frame < kPoses / 4 && kept_up; ++frame) {
        std::this_thread::sleep_until(t0 + frame * 33333us);
        on_server([&] {
            for (int k = 0; k < 4; ++k) {
                server_->publish_pose(0, kTool, pose_at(frame * 4 + k), now_ts());
            }
        });
        kept_up = readers_have(frame * 4 + 4, 0);
        EXPECT_TRUE(kept_up) << "the readers did not get every TRANSFORM of frame " << frame;
    }
    const IgtlServerStats after_poses = stats();
    EXPECT_EQ(clients(), 3U) << "a client that does not read must not be cut for TRANSFORMs";
    EXPECT_EQ(after_poses.disconnected_overflow, 0U);
    EXPECT_GT(after_poses.tracking_replaced + after_poses.tracking_dropped, 0U)
        << "the stalled client's TRANSFORMs should have been replaced or dropped";

    // Reliable messages are never dropped: past max_queue_bytes the stalled client goes.
    for (int i = 0; i < kStrings && kept_up; ++i) {
        publish_string(std::to_string(i) + text.substr(std::to_string(i).size()));
        kept_up = readers_have(kPoses, i + 1);
        EXPECT_TRUE(kept_up) << "the readers did not get string " << i;
    }
    give_up = true;
    for (auto& t : threads) {
        t.join();
    }
    if (!kept_up) {
        return;
    }
    EXPECT_EQ(stats().disconnected_overflow, 1U);
    EXPECT_TRUE(wait_for_clients(2));
    EXPECT_TRUE(stalled->wait_closed(5s));
    for (const Reader& r : got) {
        ASSERT_EQ(r.xs.size(), static_cast<std::size_t>(kPoses)) << "a reader missed TRANSFORMs";
        for (int i = 0; i < kPoses; ++i) {
            EXPECT_EQ(r.xs[static_cast<std::size_t>(i)], i);
        }
        ASSERT_EQ(r.strings.size(), static_cast<std::size_t>(kStrings));
        for (int i = 0; i < kStrings; ++i) {
            EXPECT_EQ(r.strings[static_cast<std::size_t>(i)].substr(0, std::to_string(i).size()),
                      std::to_string(i));
        }
    }
}

TEST_F(IgtlServerTest, HundredClientsAreServedAndTheHundredAndFirstIsRefused) {
    IgtlServerOptions options;
    options.max_clients = 100;
    ASSERT_NO_FATAL_FAILURE(start(options));
    std::vector<std::unique_ptr<IgtlClient>> cs;
    for (int i = 0; i < 100; ++i) {
        cs.push_back(client());
    }
    ASSERT_TRUE(wait_for_clients(100));
    {
        IgtlClient refused(port_, Transport::Posix);
        ASSERT_TRUE(refused.connected());  // the kernel accepts; the server closes it at once
        EXPECT_FALSE(refused.next(2s).has_value()) << "a refused client gets nothing";
        EXPECT_TRUE(refused.closed_by_peer());
    }
    EXPECT_EQ(stats().refused, 1U);
    EXPECT_EQ(clients(), 100U);
    publish_pose(5);
    publish_string("hello");
    for (auto& c : cs) {
        auto t = c->next(2s);
        ASSERT_TRUE(t.has_value());
        EXPECT_EQ(x_of(*t), std::optional<double>(5));
        auto s = c->next(2s);
        ASSERT_TRUE(s.has_value());
        EXPECT_EQ(text_of(*s), "hello");
    }
    // A place freed is a place taken.
    cs.pop_back();
    ASSERT_TRUE(wait_for_clients(99));
    cs.push_back(client());
    ASSERT_TRUE(wait_for_clients(100));
    EXPECT_EQ(stats().refused, 1U);
    EXPECT_EQ(stats().accepted, 101U);
}

TEST_F(IgtlServerTest, ConnectCloseChurnLeavesNoDescriptorsBehind) {
    ASSERT_NO_FATAL_FAILURE(start());
    publish_pose(1);
    const std::size_t before = test::open_fd_count();
    constexpr std::uint64_t kCycles = 2000;
    const std::string request = test::get_status_request();
    for (std::uint64_t i = 0; i < kCycles; ++i) {
        if (i % 200 == 199) {
            // Stay within the listen backlog: a full one would stall connect() on SYN retries.
            ASSERT_TRUE(test::wait_until([&] { return stats().accepted + 200 > i; }, 5s));
        }
        IgtlClient c(port_, Transport::Posix);
        ASSERT_TRUE(c.connected()) << "cycle " << i;
        if (i % 2 == 1) {
            static_cast<void>(c.send(request));  // an answer to a client that is gone
        }
    }
    ASSERT_TRUE(
        test::wait_until([&] { return stats().accepted == kCycles && clients() == 0; }, 10s))
        << stats().accepted << " accepted, " << clients() << " clients";
    EXPECT_LE(test::open_fd_count(), before + 2);
    // Still serving.
    auto c = client();
    expect_served(*c);
}

// --- order
// ----------------------------------------------------------------------------------------

TEST_F(IgtlServerTest, TransformBeforeStringAlwaysAndNewestWinsForAResumedClient) {
    IgtlServerOptions options;
    options.send_buffer_bytes = 4096;
    options.soft_queue_bytes = 512 * 1024;  // nothing dropped: only replaced
    options.max_queue_bytes = 1024 * 1024;
    ASSERT_NO_FATAL_FAILURE(start(options));
    auto reader = client();
    auto sleeper = client(Transport::Posix, 1024);

    // Groups of five poses, then the stroke's STRING; then poses without a STRING.
    constexpr int kGroups = 200;
    constexpr int kTail = 50;
    for (int g = 0; g < kGroups; ++g) {
        on_server([&] {
            for (int k = 0; k < 5; ++k) {
                server_->publish_pose(0, kTool, pose_at(g * 5 + k), now_ts());
            }
            server_->publish_string("Pointer0Stroke", std::to_string(g), now_ts());
        });
        // The reader keeps up: everything, in order.
        for (int k = 0; k < 5; ++k) {
            auto m = reader->next(2s);
            ASSERT_TRUE(m.has_value());
            ASSERT_EQ(x_of(*m), std::optional<double>(g * 5 + k));
        }
        auto s = reader->next(2s);
        ASSERT_TRUE(s.has_value());
        ASSERT_EQ(s->type, "STRING");
        ASSERT_EQ(text_of(*s), std::to_string(g));
    }
    for (int k = 0; k < kTail; ++k) {
        publish_pose(10000 + k);
    }
    const IgtlServerStats s = stats();
    EXPECT_GT(s.tracking_replaced, 0U) << "the sleeper was never behind";
    EXPECT_EQ(s.tracking_dropped, 0U);
    EXPECT_EQ(clients(), 2U);

    // The sleeper wakes up: every STRING in order, each right after its group's newest pose,
    // and the newest pose of all last.
    std::vector<std::string> strings;
    std::optional<double> last_x;
    std::size_t transforms = 0;
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    while (std::chrono::steady_clock::now() < deadline) {
        auto m = sleeper->next(300ms);
        if (!m) {
            break;
        }
        if (auto x = x_of(*m)) {
            if (last_x) {
                EXPECT_GT(*x, *last_x) << "TRANSFORMs out of order";
            }
            last_x = x;
            ++transforms;
        } else if (m->type == "STRING") {
            const int g = static_cast<int>(strings.size());
            EXPECT_EQ(text_of(*m), std::to_string(g));
            EXPECT_EQ(last_x, std::optional<double>(g * 5 + 4))
                << "STRING " << g << " must follow its group's newest TRANSFORM";
            strings.push_back(text_of(*m));
        }
    }
    EXPECT_EQ(strings.size(), static_cast<std::size_t>(kGroups));
    EXPECT_EQ(last_x, std::optional<double>(10000 + kTail - 1)) << "newest wins";
    EXPECT_LT(transforms, static_cast<std::size_t>(kGroups * 5 + kTail));
}

}  // namespace
}  // namespace zstar::daemon
