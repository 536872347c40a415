// `zstarctl igtl-check` against the daemon's real OpenIGTLink server (in process, on a TCP
// socket of this test), against nothing, and against a peer that does not speak OpenIGTLink.
#include "igtl_check.hpp"

#include <atomic>
#include <sstream>
#include <thread>

#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "igtl_server.hpp"
#include "test_util.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>

namespace zstar::ctl::igtl_check_test {
namespace {

using namespace std::chrono_literals;

struct Streams {
    std::istringstream in;
    std::ostringstream out, err;
    Io io{in, out, err};
};

/// A listening TCP socket on 127.0.0.1, port chosen by the kernel.
int listen_loopback(std::uint16_t& port) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd, 16) != 0) {
        ::close(fd);
        return -1;
    }
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
    return fd;
}

/// The daemon's IgtlServer on its own io thread, publishing a pose at 50 Hz.
class ServerFixture {
public:
    explicit ServerFixture(daemon::IgtlServerOptions options = {}) {
        options.listen_fd = listen_loopback(port);
        server = std::make_unique<daemon::IgtlServer>(io.get_executor(), options);
        server->start();
        thread = std::thread([this] {
            auto guard = boost::asio::make_work_guard(io);
            io.run();
        });
    }
    ~ServerFixture() {
        boost::asio::post(io, [this] { server->stop(); });
        io.stop();
        thread.join();
    }
    void run_on_loop(std::function<void(daemon::IgtlServer&)> f) {
        std::atomic<bool> done{false};
        boost::asio::post(io, [&] {
            f(*server);
            done = true;
        });
        test::wait_until([&] { return done.load(); }, 2000ms);
    }

    std::uint16_t port = 0;
    boost::asio::io_context io;
    std::unique_ptr<daemon::IgtlServer> server;
    std::thread thread;
};

igtl::Timestamp now_ts() {
    return igtl::to_timestamp(
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());
}

TEST(IgtlCheckTest, ShowsStatusPosesAndStringsAndSaysOk) {
    ServerFixture f;
    f.run_on_loop([](daemon::IgtlServer& s) {
        s.publish_status({igtl::StatusCode::Ok, "", "receiver streaming"}, now_ts());
    });
    std::atomic<bool> stop{false};
    std::thread publisher([&] {
        int i = 0;
        while (!stop) {
            f.run_on_loop([i](daemon::IgtlServer& s) {
                igtl::Pose p;
                p.translation_mm = {1.5, 30.25, -0.5};
                s.publish_pose(0, "Pointer0ToReference", p, now_ts());
                if (i == 10) {
                    s.publish_string(
                        "Pointer0Stroke", R"({"class":"STROKE","stroke":1})", now_ts());
                }
            });
            ++i;
            std::this_thread::sleep_for(20ms);
        }
    });
    Streams s;
    IgtlCheckOptions o;
    o.port = f.port;
    o.duration_s = 1.0;
    o.tdata_ms = 100;
    const int rc = run_igtl_check(o, s.io);
    stop = true;
    publisher.join();
    const std::string out = s.out.str();
    EXPECT_EQ(rc, 0) << out << s.err.str();
    EXPECT_NE(out.find("STATUS     zstard                OK (1) receiver streaming"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("TRANSFORM  Pointer0ToReference   [1.50 30.25 -0.50] mm"), std::string::npos)
        << out;
    EXPECT_NE(out.find(R"(STRING     Pointer0Stroke        {"class":"STROKE","stroke":1})"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("CAPABILITY zstard                TRANSFORM TDATA STRING"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("RTS_TDATA"), std::string::npos) << out;
    EXPECT_NE(out.find("TDATA      zstard                1 tool(s)  Pointer0ToReference"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("verdict: OK"), std::string::npos) << out;
}

TEST(IgtlCheckTest, NonOkStatusIsExit4WithTheReason) {
    ServerFixture f;
    f.run_on_loop([](daemon::IgtlServer& s) {
        s.publish_status({igtl::StatusCode::NotPresent, "NOT_PRESENT", "no receiver"}, now_ts());
    });
    Streams s;
    IgtlCheckOptions o;
    o.port = f.port;
    o.duration_s = 0.5;
    EXPECT_EQ(run_igtl_check(o, s.io), 4) << s.out.str();
    EXPECT_NE(s.out.str().find("status is NOT_PRESENT (no receiver)"), std::string::npos)
        << s.out.str();
}

TEST(IgtlCheckTest, NothingListeningIsExit1WithAHint) {
    std::uint16_t port = 0;
    ::close(listen_loopback(port));  // a port that was free a moment ago
    Streams s;
    IgtlCheckOptions o;
    o.port = port;
    o.duration_s = 0.5;
    EXPECT_EQ(run_igtl_check(o, s.io), 1);
    EXPECT_NE(s.err.str().find("Connection refused"), std::string::npos) << s.err.str();
    EXPECT_NE(s.err.str().find("--igtl-port " + std::to_string(port)), std::string::npos);
}

TEST(IgtlCheckTest, APeerThatIsNotOpenIgtlinkIsExit3NotAHang) {
    std::uint16_t port = 0;
    const int listener = listen_loopback(port);
    std::thread peer([listener] {
        const int c = ::accept(listener, nullptr, nullptr);
        // An HTTP-ish greeting: read as a header, its "body size" is absurd.
        const std::string junk(200, 'H');
        static_cast<void>(::send(c, junk.data(), junk.size(), MSG_NOSIGNAL));
        std::this_thread::sleep_for(300ms);
        ::close(c);
    });
    Streams s;
    IgtlCheckOptions o;
    o.port = port;
    o.duration_s = 2.0;
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(run_igtl_check(o, s.io), 3) << s.out.str();
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 1900ms);  // failed at once, not at the end
    EXPECT_NE(s.out.str().find("does not speak OpenIGTLink"), std::string::npos) << s.out.str();
    peer.join();
    ::close(listener);
}

TEST(IgtlCheckTest, ServerClosingIsExit3) {
    std::uint16_t port = 0;
    const int listener = listen_loopback(port);
    std::thread peer([listener] { ::close(::accept(listener, nullptr, nullptr)); });
    Streams s;
    IgtlCheckOptions o;
    o.port = port;
    o.duration_s = 2.0;
    EXPECT_EQ(run_igtl_check(o, s.io), 3);
    EXPECT_NE(s.out.str().find("closed the connection"), std::string::npos) << s.out.str();
    peer.join();
    ::close(listener);
}

}  // namespace
}  // namespace zstar::ctl::igtl_check_test
