// ByteStream for unit tests: scripted chunks, errors and replies, fully deterministic.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <span>
#include <system_error>
#include <variant>
#include <vector>

#include "zstar/driver/asio.hpp"
#include "zstar/driver/byte_stream.hpp"

namespace zstar::test {

/// Reads complete from queued chunks (at most `max_read` bytes each, so 1 simulates a slow
/// drip); a queued error completes the read that reaches it. Writes are recorded and passed to
/// `responder`, whose return value is queued as the device's answer.
class ScriptedByteStream final : public driver::ByteStream {
public:
    using Responder = std::function<std::vector<std::uint8_t>(std::span<const std::uint8_t>)>;

    explicit ScriptedByteStream(boost::asio::any_io_executor executor)
        : executor_(std::move(executor)) {}

    void push(std::vector<std::uint8_t> bytes);
    void push(std::string_view text);
    void push_error(std::error_code ec);
    void set_responder(Responder responder) { responder_ = std::move(responder); }
    void set_max_read(std::size_t n) { max_read_ = n == 0 ? 1 : n; }

    void async_read_some(std::span<std::byte> buffer, ReadHandler handler) override;
    void async_write(std::span<const std::byte> bytes, WriteHandler handler) override;
    void discard_input() noexcept override { ++discards_; }
    void close() noexcept override;
    [[nodiscard]] bool is_open() const noexcept override { return open_; }

    [[nodiscard]] const std::vector<std::uint8_t>& written() const noexcept { return written_; }
    [[nodiscard]] std::size_t discards() const noexcept { return discards_; }
    [[nodiscard]] std::size_t queued() const noexcept { return queue_.size(); }

private:
    using Item = std::variant<std::vector<std::uint8_t>, std::error_code>;
    void try_complete();

    boost::asio::any_io_executor executor_;
    std::deque<Item> queue_;
    std::span<std::byte> read_buffer_;
    ReadHandler read_handler_;
    Responder responder_;
    std::vector<std::uint8_t> written_;
    std::size_t max_read_ = 4096;
    std::size_t discards_ = 0;
    bool open_ = true;
};

}  // namespace zstar::test
