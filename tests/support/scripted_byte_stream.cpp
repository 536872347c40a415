// ScriptedByteStream implementation.
#include "scripted_byte_stream.hpp"

#include <algorithm>
#include <cstring>

#include "zstar/driver/error.hpp"

namespace zstar::test {

void ScriptedByteStream::push(std::vector<std::uint8_t> bytes) {
    if (!bytes.empty()) {
        queue_.emplace_back(std::move(bytes));
    }
    try_complete();
}

void ScriptedByteStream::push(std::string_view text) {
    push(std::vector<std::uint8_t>(text.begin(), text.end()));
}

void ScriptedByteStream::push_error(std::error_code ec) {
    queue_.emplace_back(ec);
    try_complete();
}

void ScriptedByteStream::async_read_some(std::span<std::byte> buffer, ReadHandler handler) {
    read_buffer_ = buffer;
    read_handler_ = std::move(handler);
    try_complete();
}

void ScriptedByteStream::try_complete() {
    if (!read_handler_ || queue_.empty()) {
        return;
    }
    auto handler = std::move(read_handler_);
    read_handler_ = nullptr;
    auto& front = queue_.front();
    if (auto* ec = std::get_if<std::error_code>(&front)) {
        const auto error = *ec;
        queue_.pop_front();
        boost::asio::post(executor_, [handler, error] { handler(error, 0); });
        return;
    }
    auto& bytes = std::get<std::vector<std::uint8_t>>(front);
    const std::size_t n = std::min({bytes.size(), read_buffer_.size(), max_read_});
    std::memcpy(read_buffer_.data(), bytes.data(), n);
    bytes.erase(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
    if (bytes.empty()) {
        queue_.pop_front();
    }
    boost::asio::post(executor_, [handler, n] { handler({}, n); });
}

void ScriptedByteStream::async_write(std::span<const std::byte> bytes, WriteHandler handler) {
    const auto* data = reinterpret_cast<const std::uint8_t*>(bytes.data());
    const std::span<const std::uint8_t> view(data, bytes.size());
    written_.insert(written_.end(), view.begin(), view.end());
    const std::size_t n = bytes.size();
    if (responder_) {
        auto reply = responder_(view);
        if (!reply.empty()) {
            queue_.emplace_back(std::move(reply));
        }
    }
    boost::asio::post(executor_, [this, handler, n] {
        handler({}, n);
        try_complete();
    });
}

void ScriptedByteStream::close() noexcept {
    open_ = false;
    if (read_handler_) {
        auto handler = std::move(read_handler_);
        read_handler_ = nullptr;
        boost::asio::post(executor_, [handler] {
            handler(std::make_error_code(std::errc::operation_canceled), 0);
        });
    }
}

}  // namespace zstar::test
