// ClientServer on a real Unix socket with real client sockets (Asio, same io_context): banner,
// WATCH policy, rate limit, fan-out to 200 clients with a non-reader, hostile input, client
// limit, SIGPIPE, idle timeout, stop() with a farewell, stale socket handling; floods of
// requests from clients that never read (reply bounds, request rate, STATUS size, memory given
// back).
#include "client_server.hpp"

#include <csignal>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "zstar/proto/codec.hpp"

#include "asio_util.hpp"
#include "test_util.hpp"

namespace zstar::daemon {
namespace {

namespace asio = boost::asio;
using Protocol = asio::local::stream_protocol;
using json = nlohmann::json;
using namespace std::chrono_literals;

class FakeHandler : public RequestHandler {
public:
    proto::Version version() override { return {"9.9.9-test", 1, 0}; }
    proto::Devices devices() override {
        proto::Device d;
        d.path = "/dev/ttyACM0";
        d.activated = true;
        d.state = "streaming";
        d.vendor_id = 0x15a2;
        d.product_id = 0x0038;
        d.sensors = {0, 1};
        return {{d}};
    }
    proto::Status status() override {
        proto::Status s;
        s.frames = 1234;
        s.lost_frames = 5;
        return s;
    }
    proto::Poll poll() override {
        proto::Poll p;
        p.time = 1.7e9;
        p.samples.push_back(proto::Sample{1, 2.5, {0, 0, 9.81}, 0, false});
        return p;
    }
    /// ?STROKES (1.4): `history` as it is, whatever was asked.
    StrokeHistoryReply strokes(const proto::StrokesRequest& request) override {
        last_strokes_request = request;
        return history;
    }
    StrokeHistoryReply history;
    proto::StrokesRequest last_strokes_request;
};

/// A client on the test's io_context: reads continuously (unless told not to), splits lines,
/// and checks that every complete line is one JSON object with a "class".
class Client {
public:
    Client(asio::io_context& io,
           const std::string& path,
           bool reading = true,
           int receive_buffer = 0)
        : socket_(io) {
        boost::system::error_code ec;
        socket_.open(Protocol(), ec);
        if (receive_buffer > 0) {
            socket_.set_option(asio::socket_base::receive_buffer_size(receive_buffer), ec);
        }
        socket_.connect(Protocol::endpoint(path), ec);
        EXPECT_FALSE(ec) << ec.message();
        if (reading) {
            read();
        }
    }

    void send(const std::string& text) {
        boost::system::error_code ec;
        asio::write(socket_, asio::buffer(text), ec);
        EXPECT_FALSE(ec) << ec.message();
    }
    /// Sends, ignoring errors (the server may already have closed the connection).
    void send_quiet(const std::string& text) {
        boost::system::error_code ec;
        asio::write(socket_, asio::buffer(text), ec);
    }
    void close() {
        boost::system::error_code ec;
        socket_.close(ec);
    }
    void start_reading() { read(); }

    [[nodiscard]] const std::vector<json>& lines() const { return lines_; }
    [[nodiscard]] std::size_t count(const std::string& cls) const {
        const auto it = counts_.find(cls);
        return it == counts_.end() ? 0 : it->second;
    }
    [[nodiscard]] const json* last(const std::string& cls) const {
        for (auto it = lines_.rbegin(); it != lines_.rend(); ++it) {
            if ((*it)["class"] == cls) {
                return &*it;
            }
        }
        return nullptr;
    }
    [[nodiscard]] bool eof() const { return eof_; }
    [[nodiscard]] std::size_t bad_lines() const { return bad_lines_; }
    /// Bytes after the last newline (nonzero at EOF would be a partial line).
    [[nodiscard]] std::size_t pending_bytes() const { return buffer_.size(); }

private:
    void read() {
        socket_.async_read_some(asio::buffer(rx_),
                                [this](const boost::system::error_code& ec, std::size_t n) {
                                    if (ec) {
                                        eof_ = true;
                                        return;
                                    }
                                    buffer_.append(rx_.data(), n);
                                    split();
                                    read();
                                });
    }
    void split() {
        std::size_t start = 0;
        for (std::size_t nl = buffer_.find('\n'); nl != std::string::npos;
             nl = buffer_.find('\n', start)) {
            auto j = json::parse(buffer_.begin() + static_cast<std::ptrdiff_t>(start),
                                 buffer_.begin() + static_cast<std::ptrdiff_t>(nl),
                                 nullptr,
                                 false);
            if (j.is_discarded() || !j.is_object() || !j.contains("class")) {
                ++bad_lines_;
            } else if (!j["class"].is_string()) {
                ++bad_lines_;
            } else {
                ++counts_[j["class"].get<std::string>()];
                lines_.push_back(std::move(j));
            }
            start = nl + 1;
        }
        buffer_.erase(0, start);
    }

    Protocol::socket socket_;
    std::array<char, 65536> rx_{};
    std::string buffer_;
    std::vector<json> lines_;
    std::map<std::string, std::size_t> counts_;
    std::size_t bad_lines_ = 0;
    bool eof_ = false;
};

OutboundMessage sample_msg(unsigned sensor, double t) {
    proto::Sample s;
    s.sensor = sensor;
    s.t = t;
    s.acc = {0.125, -0.25, 9.80665};
    return {std::make_shared<const std::string>(proto::encode(s)),
            nullptr,
            MessageKind::Sample,
            static_cast<int>(sensor),
            t};
}

OutboundMessage position_msg(unsigned sensor, double t) {
    proto::Position p;
    p.sensor = sensor;
    p.stroke = 1;
    p.t = t;
    return {std::make_shared<const std::string>(proto::encode(p)),
            nullptr,
            MessageKind::Position,
            static_cast<int>(sensor),
            t};
}

OutboundMessage stroke_start_msg(unsigned sensor, std::uint32_t n, double t) {
    return {std::make_shared<const std::string>(proto::encode(proto::StrokeStart{sensor, n, t})),
            nullptr,
            MessageKind::StrokeStart,
            static_cast<int>(sensor),
            t};
}

OutboundMessage stroke_msg(unsigned sensor, std::uint32_t n, std::size_t path_points) {
    proto::Stroke s;
    s.sensor = sensor;
    s.stroke = n;
    s.t_start = 1.0;
    s.t_end = 2.0;
    s.displacement = {0.01, 0.02, -0.001};
    s.distance = 0.0223606797749979;
    s.confidence = 0.9;
    const std::string short_line = proto::encode(s);
    std::vector<proto::PathPoint> path;
    for (std::size_t i = 0; i < path_points; ++i) {
        const double x = static_cast<double>(i) / 120.0;
        path.push_back({1.0 + x, {x * 0.0123456789, x * 0.0234567891, -x * 0.00034567891}});
    }
    s.path = std::move(path);
    return {std::make_shared<const std::string>(proto::encode(s)),
            std::make_shared<const std::string>(short_line),
            MessageKind::Stroke,
            static_cast<int>(sensor),
            2.0};
}

OutboundMessage device_msg(const std::string& state) {
    proto::Device d;
    d.path = "/dev/ttyACM0";
    d.state = state;
    return {
        std::make_shared<const std::string>(proto::encode(d)), nullptr, MessageKind::Device, -1, 0};
}

class ClientServerTest : public ::testing::Test {
protected:
    ClientServerTest() { options_.socket_path = dir_.file("zstard.sock"); }

    void start() {
        server_ = std::make_unique<ClientServer>(io_.get_executor(), options_, handler_);
        server_->start();
    }
    std::unique_ptr<Client> connect(bool reading = true, int receive_buffer = 0) {
        return std::make_unique<Client>(io_, options_.socket_path, reading, receive_buffer);
    }
    /// Connects and waits for the VERSION banner.
    std::unique_ptr<Client> connect_ready() {
        auto c = connect();
        EXPECT_TRUE(run([&] { return c->count("VERSION") == 1; }));
        return c;
    }
    /// Sends a WATCH and waits for its reply.
    void watch(Client& c, const std::string& body) {
        const std::size_t before = c.count("WATCH");
        c.send("?WATCH=" + body + ";\n");
        EXPECT_TRUE(run([&] { return c.count("WATCH") == before + 1; }));
    }
    bool run(const std::function<bool()>& predicate, std::chrono::milliseconds timeout = 2s) {
        return test::run_until(io_, predicate, timeout);
    }
    /// As run(), calling `each` after every handler: for invariants that must hold throughout.
    bool run_checking(const std::function<bool()>& predicate,
                      const std::function<void()>& each,
                      std::chrono::milliseconds timeout = 10s) {
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        each();
        while (!predicate()) {
            if (std::chrono::steady_clock::now() >= deadline) {
                return predicate();
            }
            io_.restart();
            io_.run_one_for(5ms);
            each();
        }
        return true;
    }
    /// Publishes a DEVICE marker and waits until `c` has it: everything published before it
    /// has been delivered.
    void sync(const std::vector<Client*>& clients) {
        const std::string state = "marker-" + std::to_string(++markers_);
        server_->publish(device_msg(state));
        EXPECT_TRUE(run([&] {
            return std::all_of(clients.begin(), clients.end(), [&](Client* c) {
                const json* d = c->last("DEVICE");
                return d != nullptr && (*d)["state"] == state;
            });
        }));
    }

    asio::io_context io_;
    test::TempDir dir_;
    FakeHandler handler_;
    ClientServerOptions options_;
    std::unique_ptr<ClientServer> server_;
    int markers_ = 0;
};

TEST_F(ClientServerTest, VersionBannerFirst) {
    start();
    auto c = connect();
    ASSERT_TRUE(run([&] { return !c->lines().empty(); }));
    const json& v = c->lines().front();
    EXPECT_EQ(v["class"], "VERSION");
    EXPECT_EQ(v["release"], "9.9.9-test");
    EXPECT_EQ(v["proto_major"], 1);
    EXPECT_EQ(v["proto_minor"], 0);
    EXPECT_EQ(server_->client_count(), 1U);
    struct stat st {};
    ASSERT_EQ(::stat(options_.socket_path.c_str(), &st), 0);
    EXPECT_TRUE(S_ISSOCK(st.st_mode));
    EXPECT_EQ(st.st_mode & 0777U, 0660U);
}

TEST_F(ClientServerTest, WatchDefaultPolicyAndNonWatchers) {
    start();
    auto watcher = connect_ready();
    auto idle = connect_ready();
    watch(*watcher, R"({"enable":true})");
    const json* w = watcher->last("WATCH");
    ASSERT_NE(w, nullptr);
    EXPECT_EQ((*w)["enable"], true);
    EXPECT_EQ((*w)["samples"], false);
    EXPECT_EQ((*w)["positions"], true);
    EXPECT_EQ((*w)["strokes"], true);
    EXPECT_EQ((*w)["sensor"], -1);
    EXPECT_EQ((*w)["rate"], 0);

    server_->publish(sample_msg(0, 0.0));
    server_->publish(stroke_start_msg(0, 1, 0.1));
    server_->publish(position_msg(0, 0.2));
    server_->publish(stroke_msg(0, 1, 10));
    sync({watcher.get(), idle.get()});
    EXPECT_EQ(watcher->count("SAMPLE"), 0U);
    EXPECT_EQ(watcher->count("STROKE_START"), 1U);
    EXPECT_EQ(watcher->count("POSITION"), 1U);
    EXPECT_EQ(watcher->count("STROKE"), 1U);
    EXPECT_EQ(watcher->last("STROKE")->at("path").size(), 10U);
    // Not watching: only VERSION and DEVICE.
    EXPECT_EQ(idle->lines().size(), 2U);

    watch(*watcher, R"({"samples":true,"strokes":false,"future_field":[1]})");
    server_->publish(sample_msg(0, 0.3));
    server_->publish(stroke_msg(0, 2, 10));
    sync({watcher.get()});
    EXPECT_EQ(watcher->count("SAMPLE"), 1U);
    EXPECT_EQ(watcher->count("STROKE"), 1U);

    watch(*watcher, R"({"enable":false})");
    server_->publish(sample_msg(0, 0.4));
    sync({watcher.get()});
    EXPECT_EQ(watcher->count("SAMPLE"), 1U);
    EXPECT_EQ(watcher->bad_lines(), 0U);
    EXPECT_EQ(idle->bad_lines(), 0U);
}

TEST_F(ClientServerTest, SensorFilter) {
    start();
    auto c = connect_ready();
    watch(*c, R"({"enable":true,"samples":true,"sensor":2})");
    for (unsigned s = 0; s < 4; ++s) {
        server_->publish(sample_msg(s, 0.0));
        server_->publish(stroke_msg(s, 1, 2));
    }
    sync({c.get()});
    ASSERT_EQ(c->count("SAMPLE"), 1U);
    ASSERT_EQ(c->count("STROKE"), 1U);
    EXPECT_EQ(c->last("SAMPLE")->at("sensor"), 2);
    EXPECT_EQ(c->last("STROKE")->at("sensor"), 2);
}

TEST_F(ClientServerTest, RateLimitPerClientAndSensor) {
    start();
    auto slow = connect_ready();
    auto full = connect_ready();
    watch(*slow, R"({"enable":true,"samples":true,"rate":10})");
    watch(*full, R"({"enable":true,"samples":true})");
    for (int i = 0; i < 120; ++i) {  // 1 s of device time at 120 Hz, two sensors
        server_->publish(sample_msg(0, i / 120.0));
        server_->publish(sample_msg(1, i / 120.0));
        server_->publish(position_msg(0, i / 120.0));
    }
    sync({slow.get(), full.get()});
    std::size_t s0 = 0;
    std::size_t s1 = 0;
    for (const auto& j : slow->lines()) {
        if (j["class"] == "SAMPLE") {
            (j["sensor"] == 0 ? s0 : s1) += 1;
        }
    }
    EXPECT_EQ(s0, 10U);
    EXPECT_EQ(s1, 10U);
    EXPECT_EQ(slow->count("POSITION"), 10U);
    EXPECT_EQ(full->count("SAMPLE"), 240U);
    EXPECT_EQ(full->count("POSITION"), 120U);

    // The skipped ones are counted apart from overflow drops.
    const auto status = server_->client_status();
    ASSERT_EQ(status.size(), 2U);
    EXPECT_EQ(status[0].skipped, 3U * 120U - 30U);
    EXPECT_EQ(status[0].dropped, 0U);
    EXPECT_EQ(status[1].skipped, 0U);
}

TEST_F(ClientServerTest, PathFalseGetsTheShortStroke) {
    start();
    auto short_client = connect_ready();
    auto long_client = connect_ready();
    watch(*short_client, R"({"enable":true,"path":false})");
    watch(*long_client, R"({"enable":true})");
    server_->publish(stroke_msg(0, 1, 50));
    sync({short_client.get(), long_client.get()});
    ASSERT_EQ(short_client->count("STROKE"), 1U);
    ASSERT_EQ(long_client->count("STROKE"), 1U);
    EXPECT_FALSE(short_client->last("STROKE")->contains("path"));
    EXPECT_EQ(long_client->last("STROKE")->at("path").size(), 50U);
    EXPECT_EQ(short_client->last("STROKE")->at("distance"),
              long_client->last("STROKE")->at("distance"));
}

TEST_F(ClientServerTest, RequestsAreAnswered) {
    start();
    auto c = connect_ready();
    c->send("?DEVICES;\n?STATUS;\r\n  ?POLL;  \n?VERSION;\n\n");
    ASSERT_TRUE(run([&] { return c->count("VERSION") == 2 && c->count("POLL") == 1; }));
    const json* devices = c->last("DEVICES");
    ASSERT_NE(devices, nullptr);
    EXPECT_EQ((*devices)["devices"][0]["class"], "DEVICE");
    EXPECT_EQ((*devices)["devices"][0]["vendor_id"], "15a2");
    const json* status = c->last("STATUS");
    ASSERT_NE(status, nullptr);
    EXPECT_EQ((*status)["frames"], 1234);
    EXPECT_EQ((*status)["lost_frames"], 5);
    EXPECT_EQ((*status)["clients"], 1);
    ASSERT_EQ((*status)["per_client"].size(), 1U);
    EXPECT_GE((*status)["per_client"][0]["sent"], 1);
    const json* poll = c->last("POLL");
    ASSERT_NE(poll, nullptr);
    EXPECT_EQ((*poll)["samples"][0]["class"], "SAMPLE");
    EXPECT_EQ(c->count("ERROR"), 0U);
}

TEST_F(ClientServerTest, FanOutTo200ClientsWithOneNonReader) {
    options_.max_clients = 256;
    options_.soft_queue_bytes = 8 * 1024;
    options_.max_queue_bytes = 32 * 1024;
    options_.send_buffer_bytes = 4096;
    start();
    std::vector<std::unique_ptr<Client>> readers;
    for (int i = 0; i < 199; ++i) {
        readers.push_back(connect());
    }
    auto stuck = connect(/*reading=*/false, /*receive_buffer=*/4096);
    std::vector<Client*> all;
    for (auto& r : readers) {
        all.push_back(r.get());
        r->send("?WATCH={\"enable\":true,\"samples\":true};\n");
    }
    stuck->send("?WATCH={\"enable\":true,\"samples\":true};\n");
    ASSERT_TRUE(run([&] {
        return std::all_of(all.begin(), all.end(), [](Client* c) { return c->count("WATCH"); });
    }));
    ASSERT_EQ(server_->client_count(), 200U);

    constexpr int kRounds = 25;
    const OutboundMessage stroke = stroke_msg(0, 1, 60);  // ~3.5 KB
    ASSERT_GT(stroke.line->size(), 3000U);
    for (int round = 0; round < kRounds; ++round) {
        for (int i = 0; i < 12; ++i) {
            server_->publish(sample_msg(0, (round * 12 + i) / 120.0));
        }
        server_->publish(stroke);
        const auto samples = static_cast<std::size_t>((round + 1) * 12);
        ASSERT_TRUE(run([&] {
            return std::all_of(all.begin(), all.end(), [&](Client* c) {
                return c->count("SAMPLE") == samples &&
                       c->count("STROKE") == static_cast<std::size_t>(round + 1);
            });
        })) << "round "
            << round;
    }
    EXPECT_EQ(server_->stats().disconnected_overflow, 1U);
    EXPECT_EQ(server_->client_count(), 199U);
    for (auto* c : all) {
        EXPECT_EQ(c->bad_lines(), 0U);
        EXPECT_FALSE(c->eof());
    }
    for (const auto& s : server_->client_status()) {
        EXPECT_EQ(s.dropped, 0U);
    }
    // The server still serves: a newcomer gets its banner.
    auto late = connect_ready();
    EXPECT_EQ(server_->client_count(), 200U);
}

TEST_F(ClientServerTest, NonReaderLosesSamplesBeforeBeingDisconnected) {
    options_.soft_queue_bytes = 8 * 1024;
    options_.max_queue_bytes = 32 * 1024;
    options_.send_buffer_bytes = 4096;
    start();
    auto stuck = connect(/*reading=*/false, 4096);
    stuck->send("?WATCH={\"enable\":true,\"samples\":true};\n");
    ASSERT_TRUE(run([&] {
        return server_->client_status().size() == 1 && server_->client_status()[0].sent >= 2;
    }));
    for (int i = 0; i < 2000; ++i) {
        server_->publish(sample_msg(0, i / 120.0));
    }
    auto status = server_->client_status();
    ASSERT_EQ(status.size(), 1U);
    EXPECT_GT(status[0].dropped, 1000U);
    EXPECT_GE(status[0].queued_bytes, options_.soft_queue_bytes);
    EXPECT_LE(status[0].queued_bytes, options_.max_queue_bytes);
    EXPECT_EQ(server_->stats().disconnected_overflow, 0U);
    for (std::uint32_t n = 1; n <= 100 && server_->client_count() > 0; ++n) {
        server_->publish(stroke_msg(0, n, 20));
    }
    EXPECT_EQ(server_->client_count(), 0U);
    EXPECT_EQ(server_->stats().disconnected_overflow, 1U);
    // What it had received ends on a line boundary or is cut by the close; read and check.
    stuck->start_reading();
    ASSERT_TRUE(run([&] { return stuck->eof(); }));
    EXPECT_EQ(stuck->bad_lines(), 0U);
}

// A client that pauses: the socket fills, sends go out in pieces that end mid-line, and the
// rest of each line must go first when the client reads again, so it gets every stroke whole
// and in order. Samples past the soft bound are dropped, and counted.
TEST_F(ClientServerTest, PausedReaderGetsEveryLineWholeAndInOrder) {
    options_.send_buffer_bytes = 4096;
    start();
    auto paused = connect(/*reading=*/false, /*receive_buffer=*/4096);
    paused->send("?WATCH={\"enable\":true,\"samples\":true};\n");
    ASSERT_TRUE(run([&] {
        return server_->client_status().size() == 1 && server_->client_status()[0].sent >= 2;
    }));
    constexpr std::uint32_t kStrokes = 40;
    std::size_t bytes = 0;
    for (std::uint32_t n = 1; n <= kStrokes; ++n) {
        const OutboundMessage stroke = stroke_msg(0, n, 60);
        bytes += stroke.line->size();
        server_->publish(stroke);
        server_->publish(sample_msg(0, n / 120.0));
    }
    ASSERT_GT(bytes, 100U * 1024U);  // far more than both socket buffers hold
    // Let the server write until the socket is full: a piece of some line is then in flight.
    for (int i = 0; i < 20; ++i) {
        io_.poll();
    }
    ASSERT_EQ(server_->client_status().size(), 1U);
    EXPECT_GT(server_->client_status()[0].queued_bytes, 64U * 1024U);
    paused->start_reading();
    ASSERT_TRUE(run([&] { return paused->count("STROKE") == kStrokes; }));
    sync({paused.get()});
    EXPECT_EQ(paused->bad_lines(), 0U);
    EXPECT_EQ(paused->pending_bytes(), 0U);
    std::uint32_t expected = 1;
    for (const auto& line : paused->lines()) {
        if (line["class"] == "STROKE") {
            EXPECT_EQ(line["stroke"], expected);
            EXPECT_EQ(line["path"].size(), 60U);
            ++expected;
        }
    }
    const auto status = server_->client_status();
    EXPECT_EQ(status[0].queued_bytes, 0U);
    EXPECT_GT(status[0].dropped, 0U);
    EXPECT_EQ(paused->count("SAMPLE") + status[0].dropped, kStrokes);
}

TEST_F(ClientServerTest, MalformedAndOversizedRequests) {
    options_.max_bad_requests = 4;
    start();
    auto c = connect_ready();
    c->send("?WATCH={\"enable\":tru};\n");
    ASSERT_TRUE(run([&] { return c->count("ERROR") == 1; }));
    EXPECT_NE(c->last("ERROR")->at("message").get<std::string>().find("JSON"), std::string::npos);
    c->send(std::string(5000, 'A') + "\n");
    ASSERT_TRUE(run([&] { return c->count("ERROR") == 2; }));
    EXPECT_NE(c->last("ERROR")->at("message").get<std::string>().find("longer"), std::string::npos);
    c->send("?NOPE;\n");
    ASSERT_TRUE(run([&] { return c->count("ERROR") == 3; }));
    EXPECT_EQ(c->last("ERROR")->at("message"), "unknown request ?NOPE");
    // Still open and answering.
    c->send("?VERSION;\n");
    ASSERT_TRUE(run([&] { return c->count("VERSION") == 2; }));
    EXPECT_FALSE(c->eof());
    // The fourth bad request closes the connection, after an ERROR saying so.
    c->send("?WATCH={\"rate\":\"x\"};\n");
    ASSERT_TRUE(run([&] { return c->eof(); }));
    EXPECT_EQ(c->count("ERROR"), 5U);
    EXPECT_NE(c->lines()[c->lines().size() - 2]["message"].get<std::string>().find("rate"),
              std::string::npos);
    EXPECT_EQ(c->bad_lines(), 0U);
    EXPECT_EQ(c->pending_bytes(), 0U);
    EXPECT_EQ(server_->stats().disconnected_bad, 1U);
    EXPECT_EQ(server_->stats().bad_requests, 4U);
    ASSERT_TRUE(run([&] { return server_->client_count() == 0; }));
}

TEST_F(ClientServerTest, MebibyteWithoutNewlineDisconnects) {
    start();
    auto c = connect_ready();
    auto bystander = connect_ready();
    watch(*bystander, R"({"enable":true})");
    const std::string chunk(64 * 1024, 'x');
    for (int i = 0; i < 16 && !c->eof(); ++i) {
        c->send_quiet(chunk);  // the peer closes midway
        run([] { return false; }, 5ms);
    }
    ASSERT_TRUE(run([&] { return c->eof(); }));
    EXPECT_EQ(c->count("ERROR"), 2U);  // "longer than 4096 bytes", then "too long, closing"
    EXPECT_EQ(c->bad_lines(), 0U);
    server_->publish(stroke_msg(0, 1, 3));
    sync({bystander.get()});
    EXPECT_EQ(bystander->count("STROKE"), 1U);
    EXPECT_EQ(server_->client_count(), 1U);
}

TEST_F(ClientServerTest, ClientLimitRefusesWithAnErrorLine) {
    options_.max_clients = 3;
    start();
    std::vector<std::unique_ptr<Client>> ok;
    for (int i = 0; i < 3; ++i) {
        ok.push_back(connect_ready());
    }
    auto refused = connect();
    ASSERT_TRUE(run([&] { return refused->eof(); }));
    ASSERT_EQ(refused->lines().size(), 1U);
    EXPECT_EQ(refused->lines()[0]["class"], "ERROR");
    EXPECT_EQ(refused->lines()[0]["message"], "too many clients");
    EXPECT_EQ(server_->stats().refused, 1U);
    EXPECT_EQ(server_->client_count(), 3U);
    // Existing clients are unaffected; a freed slot is reusable.
    ok[0]->send("?VERSION;\n");
    ASSERT_TRUE(run([&] { return ok[0]->count("VERSION") == 2; }));
    ok[2]->close();
    ASSERT_TRUE(run([&] { return server_->client_count() == 2; }));
    auto again = connect_ready();
    EXPECT_EQ(again->count("ERROR"), 0U);
}

TEST_F(ClientServerTest, PublishingToClosedClientsDoesNotRaiseSigpipe) {
    // The default action of SIGPIPE kills the process: the server must not depend on main().
    struct sigaction old {};
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    ASSERT_EQ(::sigaction(SIGPIPE, &dfl, &old), 0);
    start();
    std::vector<std::unique_ptr<Client>> clients;
    for (int i = 0; i < 20; ++i) {
        clients.push_back(connect_ready());
        watch(*clients.back(), R"({"enable":true,"samples":true})");
    }
    // Half close before anything is published, half while their writes are in flight.
    for (int i = 0; i < 10; ++i) {
        clients[static_cast<std::size_t>(i)]->close();
    }
    for (std::uint32_t n = 0; n < 50; ++n) {
        server_->publish(stroke_msg(0, n, 200));
        server_->publish(sample_msg(0, n / 120.0));
        if (n == 5) {
            for (std::size_t i = 10; i < 20; ++i) {
                clients[i]->close();
            }
        }
        run([] { return false; }, 1ms);
    }
    ASSERT_TRUE(run([&] { return server_->client_count() == 0; }));
    auto fresh = connect_ready();
    EXPECT_EQ(server_->client_count(), 1U);
    ::sigaction(SIGPIPE, &old, nullptr);
}

TEST_F(ClientServerTest, IdleClientsThatNeverWatchAreClosed) {
    options_.idle_timeout = std::chrono::seconds(1);
    start();
    auto idle = connect_ready();
    auto watcher = connect_ready();
    watch(*watcher, R"({"enable":true})");
    ASSERT_TRUE(run([&] { return idle->eof(); }, 3s));
    EXPECT_FALSE(watcher->eof());
    EXPECT_EQ(server_->client_count(), 1U);
}

TEST_F(ClientServerTest, StopSendsTheFarewellAndRemovesTheSocket) {
    start();
    auto a = connect_ready();
    auto b = connect_ready();
    watch(*a, R"({"enable":true})");
    const auto farewell = std::make_shared<const std::string>(
        proto::encode(proto::Message{proto::Error{"zstard stopping"}}));
    server_->stop(farewell);
    EXPECT_FALSE(std::filesystem::exists(options_.socket_path));
    ASSERT_TRUE(run([&] { return a->eof() && b->eof(); }));
    EXPECT_EQ(a->last("ERROR")->at("message"), "zstard stopping");
    EXPECT_EQ(b->last("ERROR")->at("message"), "zstard stopping");
    EXPECT_EQ(server_->client_count(), 0U);
    server_->publish(sample_msg(0, 0));  // harmless after stop
}

TEST_F(ClientServerTest, StaleSocketIsReplacedButNotOtherFiles) {
    {
        // A socket file left by a crashed daemon: bound, never unlinked.
        asio::io_context io;
        Protocol::acceptor stale(io, Protocol::endpoint(options_.socket_path));
    }
    ASSERT_TRUE(std::filesystem::exists(options_.socket_path));
    start();
    auto c = connect_ready();

    // A second server on the same live socket refuses to take it over.
    ClientServer second(io_.get_executor(), options_, handler_);
    EXPECT_THROW(second.start(), std::system_error);
    EXPECT_TRUE(std::filesystem::exists(options_.socket_path));

    ClientServerOptions file_options = options_;
    file_options.socket_path = dir_.file("not-a-socket");
    std::ofstream(file_options.socket_path) << "keep me\n";
    ClientServer third(io_.get_executor(), file_options, handler_);
    try {
        third.start();
        ADD_FAILURE() << "bound over a regular file";
    } catch (const std::system_error& e) {
        EXPECT_NE(std::string(e.what()).find(file_options.socket_path), std::string::npos);
    }
    EXPECT_TRUE(std::filesystem::is_regular_file(file_options.socket_path));
}

TEST_F(ClientServerTest, AdoptsAnInheritedListeningSocket) {
    const std::string path = dir_.file("activated.sock");
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    ASSERT_GE(fd, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::copy(path.begin(), path.end(), addr.sun_path);
    // NOLINTNEXTLINE(cppcoreguidelines-pro-type-reinterpret-cast)
    ASSERT_EQ(::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof(addr)), 0);
    ASSERT_EQ(::listen(fd, 16), 0);
    options_.socket_path.clear();
    options_.listen_fd = fd;
    start();
    EXPECT_EQ(server_->socket_path(), path);
    options_.socket_path = path;
    auto c = connect_ready();
    EXPECT_EQ(c->lines()[0]["class"], "VERSION");
}

// --- floods of requests (issue 9, defect 1) ----------------------------------------------

/// The attack of issue 9: 254 clients each send ?STATUS; (or the full list) 30 times and never
/// read, while one client watches samples. Before the fix every ?STATUS; listed every client,
/// so each non-reader held ~30 x 20 KB of its own replies and the daemon grew by ~150 MiB.
TEST_F(ClientServerTest, StatusFloodFrom254NonReadersIsBoundedAndTheWatcherMissesNothing) {
    options_.max_clients = 256;
    options_.send_buffer_bytes = 4096;  // replies back up in the server's queue, not the kernel's
    // Almost no refill: what each client gets answered is the burst alone, however long the
    // test takes (the sanitizer builds are several times slower).
    options_.max_requests_per_s = 0.001;
    start();
    auto watcher = connect_ready();  // connection 1
    watch(*watcher, R"({"enable":true,"samples":true})");
    constexpr int kHostile = 254;
    std::vector<std::unique_ptr<Client>> hostile;
    for (int i = 0; i < kHostile; ++i) {
        hostile.push_back(connect(/*reading=*/false, /*receive_buffer=*/4096));
    }
    ASSERT_TRUE(run([&] { return server_->client_count() == kHostile + 1; }, 10s));
    std::string plain;
    std::string full;
    for (int i = 0; i < 30; ++i) {
        plain += "?STATUS;\n";
        full += "?STATUS={\"clients\":true};\n";
    }
    for (int i = 0; i < kHostile; ++i) {
        hostile[static_cast<std::size_t>(i)]->send(i % 2 == 0 ? plain : full);
    }

    // While the floods are read and answered, samples go out; no non-reader may ever hold more
    // than the reply bound (they watch nothing: all they have queued is replies).
    std::uint64_t largest = 0;
    const auto check = [&] {
        for (const auto& c : server_->client_status()) {
            if (c.id != 1) {
                largest = std::max(largest, c.queued_bytes);
            }
        }
    };
    constexpr int kRounds = 50;
    for (int round = 0; round < kRounds; ++round) {
        for (int i = 0; i < 12; ++i) {
            server_->publish(sample_msg(0, (round * 12 + i) / 120.0));
        }
        const auto samples = static_cast<std::size_t>((round + 1) * 12);
        ASSERT_TRUE(run_checking([&] { return watcher->count("SAMPLE") == samples; }, check, 60s))
            << "round " << round;
    }
    EXPECT_LE(largest, options_.max_reply_bytes);

    // Every sample, in order, none missing, none dropped for the watcher.
    std::size_t k = 0;
    for (const auto& line : watcher->lines()) {
        if (line["class"] == "SAMPLE") {
            EXPECT_EQ(line["t"].get<double>(), static_cast<double>(k) / 120.0) << "sample " << k;
            ++k;
        }
    }
    EXPECT_EQ(k, static_cast<std::size_t>(kRounds * 12));
    EXPECT_EQ(watcher->bad_lines(), 0U);
    EXPECT_EQ(server_->client_status().front().dropped, 0U);

    // The non-readers read at last: within the bounds nobody was disconnected; each got a
    // burst of answers, then one ERROR for the rest; short STATUS lists itself alone.
    for (auto& h : hostile) {
        h->start_reading();
    }
    // A generous deadline: 254 clients read their replies while `check` walks all of them
    // after every handler (slow under the sanitizers); it bounds a hang, not a speed.
    ASSERT_TRUE(run_checking(
        [&] {
            return std::all_of(hostile.begin(), hostile.end(), [](const auto& h) {
                return h->count("ERROR") == 1;
            });
        },
        check,
        60s));
    sync([&] {
        std::vector<Client*> all{watcher.get()};
        for (auto& h : hostile) {
            all.push_back(h.get());
        }
        return all;
    }());
    EXPECT_LE(largest, options_.max_reply_bytes);
    EXPECT_EQ(server_->stats().disconnected_overflow, 0U);
    EXPECT_EQ(server_->client_count(), static_cast<std::size_t>(kHostile + 1));
    for (int i = 0; i < kHostile; ++i) {
        const Client& h = *hostile[static_cast<std::size_t>(i)];
        EXPECT_EQ(h.bad_lines(), 0U);
        EXPECT_FALSE(h.eof());
        EXPECT_NE(h.last("ERROR")->at("message").get<std::string>().find("too many requests"),
                  std::string::npos);
        const bool asked_full = i % 2 == 1;
        // A burst of 20: all of them short; the full list costs 16 at 255 clients.
        EXPECT_LE(h.count("STATUS"), asked_full ? 2U : 21U) << "client " << i;
        EXPECT_GE(h.count("STATUS"), asked_full ? 1U : 20U) << "client " << i;
        for (const auto& line : h.lines()) {
            if (line["class"] == "STATUS") {
                EXPECT_EQ(line["per_client"].size(),
                          asked_full ? line["clients"].get<std::size_t>() : 1U);
            }
        }
    }
}

/// ?STATUS; does not grow with the number of clients; ?STATUS={"clients":true}; lists them.
TEST_F(ClientServerTest, StatusSizeDoesNotGrowWithTheClientsUnlessAsked) {
    start();
    auto asker = connect_ready();
    asker->send("?STATUS;\n");
    ASSERT_TRUE(run([&] { return asker->count("STATUS") == 1; }));
    const std::size_t alone = asker->last("STATUS")->dump().size();
    std::vector<std::unique_ptr<Client>> others;
    for (int i = 0; i < 200; ++i) {
        others.push_back(connect());
    }
    ASSERT_TRUE(run([&] { return server_->client_count() == 201; }, 10s));
    asker->send("?STATUS;\n");
    ASSERT_TRUE(run([&] { return asker->count("STATUS") == 2; }));
    const json crowded = *asker->last("STATUS");
    EXPECT_EQ(crowded["clients"], 201);
    ASSERT_EQ(crowded["per_client"].size(), 1U);
    EXPECT_EQ(crowded["per_client"][0]["id"], 1);  // the asker's own entry
    // Only the digits of counters may differ ("clients":1 -> 201, its own "sent" ...).
    EXPECT_LE(crowded.dump().size(), alone + 16);

    asker->send("?STATUS={\"clients\":true};\n");
    ASSERT_TRUE(run([&] { return asker->count("STATUS") == 3; }));
    const json& full = *asker->last("STATUS");
    ASSERT_EQ(full["per_client"].size(), 201U);
    EXPECT_EQ(full["per_client"][0]["id"], 1);
    EXPECT_EQ(full["per_client"][200]["id"], 201);
    EXPECT_EQ(asker->count("ERROR"), 0U);
}

/// Past its burst a client gets one ERROR, then its requests are ignored (no reply) until its
/// rate is within the limit; the connection stays open.
TEST_F(ClientServerTest, RequestFloodIsAnsweredOnceWithAnErrorThenIgnored) {
    options_.request_burst = 10;
    options_.max_requests_per_s = 1;
    start();
    auto c = connect_ready();
    std::string flood;
    for (int i = 0; i < 100; ++i) {
        flood += "?VERSION;\n";
    }
    c->send(flood);
    ASSERT_TRUE(run([&] { return server_->stats().requests_rate_limited >= 89; }));
    sync({c.get()});
    const std::size_t answered = c->count("VERSION") - 1;  // the banner
    // The burst; a second's refill would be one more (the flood is read in microseconds).
    EXPECT_GE(answered, 10U);
    EXPECT_LE(answered, 11U);
    EXPECT_EQ(server_->stats().requests_rate_limited, 100U - answered);
    ASSERT_EQ(c->count("ERROR"), 1U);
    EXPECT_NE(c->last("ERROR")->at("message").get<std::string>().find("too many requests"),
              std::string::npos);
    EXPECT_EQ(server_->stats().bad_requests, 0U);
    EXPECT_FALSE(c->eof());

    // Within the rate again (one token a second): answered, and a new flood gets a new ERROR.
    run([] { return false; }, 1200ms);
    c->send("?VERSION;\n");
    ASSERT_TRUE(run([&] { return c->count("VERSION") == answered + 2; }));
    c->send(flood);
    ASSERT_TRUE(run([&] { return c->count("ERROR") == 2; }));
    EXPECT_FALSE(c->eof());
    EXPECT_EQ(server_->client_count(), 1U);
}

/// Replies past the per-client byte bound disconnect the client (counted, logged), whatever
/// request made them; the bystander keeps being served.
TEST_F(ClientServerTest, RepliesPastTheByteBoundDisconnect) {
    options_.send_buffer_bytes = 4096;
    options_.max_reply_bytes = 8 * 1024;
    options_.max_replies = 100000;
    options_.request_burst = 100000;  // the request rate is not what this is about
    options_.max_requests_per_s = 100000;
    start();
    auto bystander = connect_ready();
    watch(*bystander, R"({"enable":true})");
    auto stuck = connect(/*reading=*/false, /*receive_buffer=*/4096);
    ASSERT_TRUE(run([&] { return server_->client_count() == 2; }));
    std::string flood;
    for (int i = 0; i < 2000; ++i) {
        flood += i % 2 == 0 ? "?DEVICES;\n" : "?POLL;\n";
    }
    stuck->send(flood);
    std::uint64_t largest = 0;
    ASSERT_TRUE(run_checking([&] { return server_->stats().disconnected_overflow == 1; },
                             [&] {
                                 for (const auto& c : server_->client_status()) {
                                     if (c.id == 2) {
                                         largest = std::max(largest, c.queued_bytes);
                                     }
                                 }
                             }));
    EXPECT_LE(largest, options_.max_reply_bytes);
    EXPECT_EQ(server_->client_count(), 1U);
    stuck->start_reading();
    ASSERT_TRUE(run([&] { return stuck->eof(); }));
    EXPECT_EQ(stuck->bad_lines(), 0U);  // whole lines (a cut last one is not counted)
    EXPECT_GT(stuck->count("DEVICES"), 0U);
    server_->publish(stroke_msg(0, 1, 3));
    sync({bystander.get()});
    EXPECT_EQ(bystander->count("STROKE"), 1U);
}

/// The same bound counted in replies: many small ones disconnect as well.
TEST_F(ClientServerTest, RepliesPastTheCountBoundDisconnect) {
    options_.send_buffer_bytes = 4096;
    options_.max_reply_bytes = 1024 * 1024;
    options_.max_replies = 4;
    options_.request_burst = 100000;
    options_.max_requests_per_s = 100000;
    start();
    auto stuck = connect(/*reading=*/false, /*receive_buffer=*/4096);
    ASSERT_TRUE(run([&] { return server_->client_count() == 1; }));
    std::string flood;
    for (int i = 0; i < 5000; ++i) {
        flood += "?VERSION;\n";
    }
    stuck->send(flood);
    const std::size_t version_bytes = proto::encode(proto::Message{handler_.version()}).size();
    std::uint64_t largest = 0;
    ASSERT_TRUE(run_checking([&] { return server_->stats().disconnected_overflow == 1; },
                             [&] {
                                 for (const auto& c : server_->client_status()) {
                                     largest = std::max(largest, c.queued_bytes);
                                 }
                             }));
    EXPECT_LE(largest, options_.max_replies * version_bytes);
    EXPECT_EQ(server_->client_count(), 0U);
}

/// A burst of disconnects gives memory back (malloc_trim) once, a while after it; a single
/// client leaving does not.
TEST_F(ClientServerTest, ABurstOfDisconnectsGivesMemoryBackOnce) {
    start();
    std::vector<std::unique_ptr<Client>> clients;
    for (int i = 0; i < 20; ++i) {
        clients.push_back(connect_ready());
    }
    auto stays = connect_ready();
    auto leaves_later = connect_ready();
    for (auto& c : clients) {
        c->close();
    }
    ASSERT_TRUE(run([&] { return server_->client_count() == 2; }));
#if defined(__GLIBC__)
    ASSERT_TRUE(run([&] { return server_->stats().memory_trims == 1; }, 5s));
#endif
    leaves_later->close();
    ASSERT_TRUE(run([&] { return server_->client_count() == 1; }));
    run([] { return false; }, 1500ms);
    EXPECT_LE(server_->stats().memory_trims, 1U);
    stays->send("?VERSION;\n");
    ASSERT_TRUE(run([&] { return stays->count("VERSION") == 2; }));
}

// --- ?STROKES (1.4) ------------------------------------------------------------------------------

/// A history of `n` STROKE lines with `points` path points each (shared, as the daemon's).
StrokeHistoryReply history_of(std::uint32_t n, std::size_t points, std::uint32_t limit) {
    StrokeHistoryReply h;
    h.limit = limit;
    for (std::uint32_t i = 1; i <= n; ++i) {
        h.lines.push_back(stroke_msg(0, i, points).line);
    }
    return h;
}

std::size_t bytes_of(const StrokeHistoryReply& h) {
    std::size_t total = 0;
    for (const auto& l : h.lines) {
        total += l->size();
    }
    return total;
}

/// The history goes out as shared lines, oldest first, then the STROKES summary; the request
/// reaches the handler as parsed. A history far over the reply bound (32 KiB) is delivered
/// whole to a client that reads late: its lines are counted against the queue's bounds, not
/// its replies'.
TEST_F(ClientServerTest, StrokeHistoryLargerThanTheReplyBoundIsDeliveredWhole) {
    options_.send_buffer_bytes = 4096;
    handler_.history = history_of(24, 60, 32);
    const std::size_t total = bytes_of(handler_.history);
    ASSERT_GT(total, 3 * options_.max_reply_bytes);
    ASSERT_LT(total, options_.max_queue_bytes);
    start();
    auto late = connect(/*reading=*/false, /*receive_buffer=*/4096);
    ASSERT_TRUE(run([&] { return server_->client_count() == 1; }));
    late->send("?STROKES={\"last\":24,\"sensor\":0,\"path\":true};\n");
    // Held by the server, well past the reply bound, and the client still connected.
    ASSERT_TRUE(run([&] {
        const auto clients = server_->client_status();
        return server_->stats().disconnected_overflow > 0 ||
               (!clients.empty() && clients[0].queued_bytes > 2 * options_.max_reply_bytes);
    }));
    EXPECT_EQ(server_->stats().disconnected_overflow, 0U);
    EXPECT_EQ(handler_.last_strokes_request,
              (proto::StrokesRequest{.last = 24, .sensor = 0, .path = true}));
    late->start_reading();
    ASSERT_TRUE(run([&] { return late->count("STROKES") == 1; }));
    EXPECT_EQ(server_->stats().disconnected_overflow, 0U);
    EXPECT_FALSE(late->eof());
    EXPECT_EQ(late->count("STROKE"), 24U);
    EXPECT_EQ(late->count("ERROR"), 0U);
    EXPECT_EQ(late->bad_lines(), 0U);
    // VERSION, the 24 strokes in order, STROKES last.
    const auto& lines = late->lines();
    ASSERT_EQ(lines.size(), 26U);
    EXPECT_EQ(lines.front()["class"], "VERSION");
    for (std::size_t i = 1; i <= 24; ++i) {
        EXPECT_EQ(lines[i]["class"], "STROKE");
        EXPECT_EQ(lines[i]["stroke"], i);
        EXPECT_EQ(lines[i]["path"].size(), 60U);
    }
    EXPECT_EQ(lines.back(), json::parse(R"({"class":"STROKES","count":24,"limit":32})"));
}

/// An empty history (or none kept) is the summary alone; the request needs no WATCH.
TEST_F(ClientServerTest, EmptyStrokeHistoryIsTheSummaryAlone) {
    start();
    auto c = connect_ready();
    c->send("?STROKES;\n");
    ASSERT_TRUE(run([&] { return c->count("STROKES") == 1; }));
    EXPECT_EQ(*c->last("STROKES"), json::parse(R"({"class":"STROKES","count":0,"limit":0})"));
    EXPECT_EQ(handler_.last_strokes_request, proto::StrokesRequest{});
    c->send("?STROKES={\"last\":0};\n");
    ASSERT_TRUE(run([&] { return c->count("ERROR") == 1; }));
    EXPECT_NE(c->last("ERROR")->at("message").get<std::string>().find("last"), std::string::npos);
}

/// A history the client's queue cannot take disconnects it (overflow), as a broadcast STROKE
/// would; nothing of it is dropped silently.
TEST_F(ClientServerTest, StrokeHistoryPastTheQueueBoundDisconnectsLikeAnyOverflow) {
    options_.send_buffer_bytes = 4096;
    options_.soft_queue_bytes = 16 * 1024;
    options_.max_queue_bytes = 64 * 1024;
    handler_.history = history_of(40, 60, 40);
    ASSERT_GT(bytes_of(handler_.history), 2 * options_.max_queue_bytes);
    start();
    auto bystander = connect_ready();
    watch(*bystander, R"({"enable":true})");
    auto late = connect(/*reading=*/false, /*receive_buffer=*/4096);
    ASSERT_TRUE(run([&] { return server_->client_count() == 2; }));
    late->send("?STROKES;\n");
    ASSERT_TRUE(run([&] { return server_->stats().disconnected_overflow == 1; }));
    EXPECT_EQ(server_->client_count(), 1U);
    late->start_reading();
    ASSERT_TRUE(run([&] { return late->eof(); }));
    EXPECT_EQ(late->count("STROKES"), 0U);
    EXPECT_LT(late->count("STROKE"), 40U);
    server_->publish(stroke_msg(0, 99, 3));
    sync({bystander.get()});
    EXPECT_EQ(bystander->count("STROKE"), 1U);
}

/// ?STROKES costs one request more per 32 KiB of history it sends: with a burst of 20 and no
/// refill to speak of, a ~100 KiB history is answered 5 times (4 each), then the ERROR; a short
/// history costs 1.
TEST_F(ClientServerTest, StrokeHistoryCostsOneRequestPer32KiBItSends) {
    options_.request_burst = 20;
    options_.max_requests_per_s = 0.01;
    handler_.history = history_of(18, 80, 32);
    const std::size_t total = bytes_of(handler_.history);
    ASSERT_GE(total, 3 * 32 * 1024);
    ASSERT_LT(total, 4 * 32 * 1024);
    start();
    auto c = connect_ready();
    std::string six;
    for (int i = 0; i < 6; ++i) {
        six += "?STROKES;\n";
    }
    c->send(six);
    ASSERT_TRUE(run([&] { return c->count("STROKES") + c->count("ERROR") == 6; }, 5s));
    EXPECT_EQ(c->count("STROKES"), 5U);
    EXPECT_EQ(c->count("STROKE"), 5U * 18U);
    ASSERT_EQ(c->count("ERROR"), 1U);
    EXPECT_NE(c->last("ERROR")->at("message").get<std::string>().find("too many requests"),
              std::string::npos);

    auto d = connect_ready();
    handler_.history = history_of(2, 3, 32);  // a few hundred bytes: one request each
    std::string twenty;
    for (int i = 0; i < 20; ++i) {
        twenty += "?STROKES;\n";
    }
    d->send(twenty);
    ASSERT_TRUE(run([&] { return d->count("STROKES") == 20; }));
    EXPECT_EQ(d->count("ERROR"), 0U);
}

}  // namespace
}  // namespace zstar::daemon
