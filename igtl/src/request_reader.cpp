// Request reader: header (58 bytes) -> checks -> body kept, skipped, or none.
//
// The header is decoded with the library's C layer (igtl_header + its byte-order conversion)
// rather than igtl::MessageBase::Unpack, which stores the 64-bit body size in an int and
// accepts only version-1 headers. STT_TDATA's body is decoded the same way (igtl_stt_tdata),
// never through StartTrackingDataMessage::UnpackBody: that reads 36 bytes whatever the body
// size and copies the 32-byte coordinate name without a terminating NUL (library 1.11).
#include "zstar/igtl/request_reader.hpp"

#include <algorithm>
#include <cstring>

#include <igtl_header.h>
#include <igtl_tdata.h>
#include <igtl_util.h>

namespace zstar::igtl {
namespace {

std::string printable(const char* field, std::size_t size) {
    std::string out;
    for (std::size_t i = 0; i < size && field[i] != '\0'; ++i) {
        const auto c = static_cast<unsigned char>(field[i]);
        out.push_back(c >= 0x20 && c < 0x7F ? static_cast<char>(c) : '?');
    }
    return out;
}

RequestType type_of(std::string_view name) noexcept {
    if (name == "GET_STATUS") {
        return RequestType::GetStatus;
    }
    // The type field holds 12 characters: GET_TRANS is the library's name; a client that
    // writes the long form gets it cut to GET_TRANSFOR.
    if (name == "GET_TRANS" || name == "GET_TRANSFOR") {
        return RequestType::GetTransform;
    }
    if (name == "GET_CAPABIL" || name == "GET_CAPABILI") {
        return RequestType::GetCapability;
    }
    if (name == "STT_TDATA") {
        return RequestType::StartTracking;
    }
    if (name == "STP_TDATA") {
        return RequestType::StopTracking;
    }
    return RequestType::Other;
}

std::string describe(const Request& r) {
    return "'" + r.type_name + "' device '" +
           printable(r.device_name.data(), r.device_name.size()) + "'";
}

}  // namespace

std::string_view to_string(ReadError e) noexcept {
    switch (e) {
        case ReadError::BadCrc:
            return "CRC mismatch";
        case ReadError::BadBody:
            return "malformed body";
        case ReadError::BodyTooLarge:
            return "body too large for its type";
        case ReadError::BadVersion:
            return "header version 0";
        case ReadError::SkipTooLarge:
            return "body size over the limit";
    }
    return "error";
}

bool is_fatal(ReadError e) noexcept {
    return e == ReadError::BadVersion || e == ReadError::SkipTooLarge;
}

RequestReader::RequestReader(ReaderLimits limits)
    : limits_(limits) {}

std::size_t RequestReader::pending_bytes() const noexcept {
    switch (state_) {
        case State::Header:
            return header_fill_;
        case State::Body:
            return kHeaderSize + body_fill_;
        case State::Skip:
            return kHeaderSize;
    }
    return 0;
}

bool RequestReader::feed(std::span<const std::uint8_t> bytes, RequestVisitor& visitor) {
    while (!bytes.empty() && !failed_) {
        switch (state_) {
            case State::Header: {
                const std::size_t n = std::min(bytes.size(), kHeaderSize - header_fill_);
                std::memcpy(header_.data() + header_fill_, bytes.data(), n);
                header_fill_ += n;
                bytes = bytes.subspan(n);
                if (header_fill_ == kHeaderSize) {
                    header_fill_ = 0;
                    on_header(visitor);
                }
                break;
            }
            case State::Body: {
                const std::size_t n = std::min(bytes.size(), body_.size() - body_fill_);
                std::memcpy(body_.data() + body_fill_, bytes.data(), n);
                body_fill_ += n;
                bytes = bytes.subspan(n);
                if (body_fill_ == body_.size()) {
                    on_body(visitor);
                }
                break;
            }
            case State::Skip: {
                const auto n =
                    static_cast<std::size_t>(std::min<std::uint64_t>(bytes.size(), skip_left_));
                skip_left_ -= n;
                stats_.bytes_skipped += n;
                bytes = bytes.subspan(n);
                if (skip_left_ == 0) {
                    state_ = State::Header;
                }
                break;
            }
        }
    }
    return !failed_;
}

void RequestReader::on_header(RequestVisitor& visitor) {
    static_assert(sizeof(igtl_header) == kHeaderSize);
    igtl_header h;
    std::memcpy(&h, header_.data(), sizeof h);
    igtl_header_convert_byte_order(&h);

    current_ = Request{};
    current_.type_name = printable(h.name, IGTL_HEADER_TYPE_SIZE);
    // The device name field need not end in NUL: a 20-character name fills it.
    const char* name_begin = h.device_name;
    const char* name_end = std::find(name_begin, name_begin + IGTL_HEADER_NAME_SIZE, '\0');
    current_.device_name.assign(name_begin, name_end);
    current_.header_version = h.version;
    current_.body_size = h.body_size;
    current_.type = type_of(current_.type_name);
    crc_ = h.crc;
    ++stats_.messages;

    const std::string detail =
        describe(current_) + ", body " + std::to_string(h.body_size) + " bytes";
    if (h.version == 0) {
        failed_ = true;
        ++stats_.errors;
        visitor.on_error(ReadError::BadVersion, detail);
        return;
    }
    if (h.body_size > limits_.max_skip_bytes) {
        failed_ = true;
        ++stats_.errors;
        visitor.on_error(ReadError::SkipTooLarge, detail);
        return;
    }
    const bool answered = current_.type != RequestType::Other;
    if (answered && h.body_size > limits_.max_body_bytes) {
        ++stats_.errors;
        visitor.on_error(ReadError::BodyTooLarge, detail);
        skip_left_ = h.body_size;
        state_ = State::Skip;
        return;
    }
    if (!answered) {
        ++stats_.skipped;
        skip_left_ = h.body_size;
        state_ = skip_left_ > 0 ? State::Skip : State::Header;
        return;
    }
    body_.assign(static_cast<std::size_t>(h.body_size), 0);
    body_fill_ = 0;
    if (body_.empty()) {
        on_body(visitor);
    } else {
        state_ = State::Body;
    }
}

void RequestReader::on_body(RequestVisitor& visitor) {
    state_ = State::Header;
    // A kept body is small, but it is never held between messages, whatever the outcome.
    std::vector<std::uint8_t> body;
    body.swap(body_);
    const std::string detail =
        describe(current_) + ", body " + std::to_string(current_.body_size) + " bytes";
    if (!body.empty()) {
        const igtl_uint64 crc = crc64(body.data(), body.size(), crc64(nullptr, 0, 0ULL));
        if (crc != crc_) {
            ++stats_.errors;
            visitor.on_error(ReadError::BadCrc, detail);
            return;
        }
    }
    if (current_.type == RequestType::StartTracking) {
        // Version 1 bodies are the STT_TDATA struct itself; later versions put an extended
        // header before it, which zstard does not parse: they get the default resolution.
        if (current_.header_version == 1) {
            if (body.size() < IGTL_STT_TDATA_SIZE) {
                ++stats_.errors;
                visitor.on_error(ReadError::BadBody, detail);
                return;
            }
            igtl_stt_tdata stt;
            std::memcpy(&stt, body.data(), IGTL_STT_TDATA_SIZE);
            igtl_stt_tdata_convert_byte_order(&stt);
            current_.resolution_ms = stt.resolution;
        }
    }
    ++stats_.requests;
    visitor.on_request(current_);
}

}  // namespace zstar::igtl
