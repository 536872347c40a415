// ClientWriter on a real socket pair (no mocks): lines wait until the flush asked for, leave
// whole and in order through partial writes and waits for writability, a broken connection is
// reported once, and nothing is written or reported once the owner has closed the socket.
#include "client_writer.hpp"

#include <array>
#include <cerrno>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <gtest/gtest.h>

#include "asio_util.hpp"

namespace zstar::daemon {
namespace {

namespace asio = boost::asio;
using Socket = ClientWriter::Socket;
using namespace std::chrono_literals;

ClientWriter::Line line(const std::string& text) {
    return std::make_shared<const std::string>(text);
}

struct FakeOwner final : ClientWriter::Owner {
    void flush_later() override { ++flush_requests; }
    void on_written() override { ++written; }
    void on_write_failed(std::string_view reason) override {
        failures.emplace_back(reason);
        if (on_failure) {
            on_failure();
        }
    }
    std::shared_ptr<void> keep_alive() override { return token; }

    int flush_requests = 0;
    int written = 0;
    std::vector<std::string> failures;
    std::function<void()> on_failure;  ///< what the session does: close the socket
    std::shared_ptr<int> token = std::make_shared<int>(0);
};

class ClientWriterTest : public ::testing::Test {
protected:
    ClientWriterTest() {
        asio::local::connect_pair(socket_, peer_);
        peer_.non_blocking(true);
        owner_.on_failure = [this] {
            close();
        };
    }

    void close() {
        boost::system::error_code ec;
        socket_.close(ec);
        writer_.clear();
    }

    /// Everything the peer can read now.
    std::string read_peer() {
        std::string out;
        std::array<char, 65536> buf{};
        for (;;) {
            boost::system::error_code ec;
            const std::size_t n = peer_.read_some(asio::buffer(buf), ec);
            if (ec) {
                return out;
            }
            out.append(buf.data(), n);
        }
    }

    /// A small send buffer and more lines than it takes: the writer ends up waiting.
    std::string fill_socket() {
        socket_.set_option(asio::socket_base::send_buffer_size(4096));
        std::string expected;
        for (int i = 0; i < 2000; ++i) {
            const std::string text = "line " + std::to_string(i) + std::string(90, 'x') + "\n";
            writer_.push(line(text), i % 3 == 0);
            expected += text;
        }
        writer_.flush_soon();
        writer_.flush();
        return expected;
    }

    asio::io_context io_;
    Socket socket_{io_};
    Socket peer_{io_};
    FakeOwner owner_;
    ClientWriter writer_{socket_, owner_};
};

TEST_F(ClientWriterTest, LinesWaitForTheFlushAskedForOnce) {
    writer_.push(line("a\n"));
    writer_.push(line("b\n"), /*reply=*/true);
    writer_.flush_soon();
    writer_.push(line("c\n"));
    writer_.flush_soon();
    writer_.flush_soon();
    EXPECT_EQ(owner_.flush_requests, 1);
    EXPECT_EQ(read_peer(), "");
    EXPECT_EQ(writer_.queue().size(), 3U);
    EXPECT_EQ(writer_.queue().bytes(), 6U);
    EXPECT_EQ(writer_.queue().replies(), 1U);

    writer_.flush();
    EXPECT_EQ(read_peer(), "a\nb\nc\n");
    EXPECT_EQ(owner_.written, 1);
    EXPECT_TRUE(writer_.queue().empty());
    EXPECT_EQ(writer_.queue().replies(), 0U);
    EXPECT_FALSE(writer_.waiting());

    // The next flush is asked for anew; write_now() writes without one.
    writer_.push(line("d\n"));
    writer_.flush_soon();
    EXPECT_EQ(owner_.flush_requests, 2);
    writer_.push(line("e\n"));
    writer_.write_now();
    EXPECT_EQ(read_peer(), "d\ne\n");
    EXPECT_EQ(owner_.written, 2);
    EXPECT_TRUE(owner_.failures.empty());
}

TEST_F(ClientWriterTest, FullSocketWaitsForWritabilityAndLinesArriveWholeInOrder) {
    const std::string expected = fill_socket();
    ASSERT_TRUE(writer_.waiting());
    EXPECT_EQ(owner_.written, 0);
    const std::size_t left = writer_.queue().bytes();
    EXPECT_GT(left, 0U);
    EXPECT_LT(left, expected.size());
    EXPECT_EQ(owner_.token.use_count(), 2);  // the pending wait holds its owner

    // Meanwhile nobody else writes: not write_now(), and no flush is asked for.
    writer_.push(line("tail\n"));
    writer_.write_now();
    writer_.flush_soon();
    EXPECT_EQ(writer_.queue().bytes(), left + 5);
    EXPECT_EQ(owner_.flush_requests, 1);
    EXPECT_EQ(owner_.token.use_count(), 2);  // still the one wait

    std::string received;
    ASSERT_TRUE(test::run_until(
        io_,
        [&] {
            received += read_peer();
            return owner_.written > 0;
        },
        10s));
    received += read_peer();
    EXPECT_EQ(received, expected + "tail\n");
    EXPECT_EQ(owner_.written, 1);
    EXPECT_TRUE(owner_.failures.empty());
    EXPECT_FALSE(writer_.waiting());
    EXPECT_TRUE(writer_.queue().empty());
    EXPECT_EQ(owner_.token.use_count(), 1);
}

TEST_F(ClientWriterTest, BrokenConnectionIsReportedOnceAndNothingMoreIsWritten) {
    peer_.close();
    writer_.push(line("a\n"));
    writer_.write_now();
    ASSERT_EQ(owner_.failures.size(), 1U);
    EXPECT_EQ(owner_.failures[0], std::generic_category().message(EPIPE));
    EXPECT_FALSE(socket_.is_open());
    EXPECT_TRUE(writer_.queue().empty());

    writer_.push(line("b\n"));
    writer_.write_now();
    writer_.flush_soon();
    writer_.flush();
    EXPECT_EQ(owner_.failures.size(), 1U);
    EXPECT_EQ(owner_.flush_requests, 0);
    EXPECT_EQ(owner_.written, 0);
}

TEST_F(ClientWriterTest, PeerGoneWhileWaitingIsReported) {
    fill_socket();
    ASSERT_TRUE(writer_.waiting());
    peer_.close();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return !owner_.failures.empty(); }, 10s));
    EXPECT_EQ(owner_.failures.size(), 1U);
    EXPECT_EQ(owner_.written, 0);
    EXPECT_FALSE(writer_.waiting());
    EXPECT_FALSE(socket_.is_open());
    io_.restart();
    io_.poll();
    EXPECT_EQ(owner_.token.use_count(), 1);
}

TEST_F(ClientWriterTest, ClosedWhileWaitingEndsQuietly) {
    fill_socket();
    ASSERT_TRUE(writer_.waiting());
    close();
    ASSERT_TRUE(test::run_until(
        io_, [&] { return !writer_.waiting(); }, 10s));
    EXPECT_TRUE(owner_.failures.empty());
    EXPECT_EQ(owner_.written, 0);
    EXPECT_EQ(owner_.token.use_count(), 1);
    writer_.push(line("a\n"));
    writer_.write_now();
    EXPECT_TRUE(owner_.failures.empty());
    EXPECT_EQ(owner_.written, 0);
}

}  // namespace
}  // namespace zstar::daemon
