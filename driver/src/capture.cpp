// Capture file reader and writer (format: driver/CAPTURE.md).
#include "zstar/driver/capture.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string_view>
#include <utility>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "zstar/driver/error.hpp"

namespace zstar::driver {
namespace {

constexpr std::array<char, 8> kMagic{'Z', 'S', 'T', 'A', 'R', 'C', 'A', 'P'};
constexpr std::uint16_t kVersion = 1;
constexpr std::size_t kHeaderSize = 8 + 2 + 2 + 4;
constexpr std::size_t kRecordHeaderSize = 1 + 8 + 4;
/// Metadata is a handful of short lines; anything larger is a corrupt or hostile length field.
constexpr std::uint32_t kMaxMetadataBytes = 64 * 1024;
/// Captures are seconds long (kilobytes); refuse to slurp anything absurd.
constexpr std::size_t kMaxFileBytes = Capture::kMaxFileBytes;

[[noreturn]] void fail(const std::string& name, std::size_t offset, const std::string& what) {
    throw std::system_error(make_error_code(Errc::BadCapture),
                            name + ": byte offset " + std::to_string(offset) + ": " + what);
}

std::string short_field(const char* what, std::size_t need, std::size_t left) {
    return std::string("truncated ") + what + ": need " + std::to_string(need) +
           " bytes, file has " + std::to_string(left) + " left";
}

/// Bounds-checked little-endian cursor over the file contents. Every read names what it was
/// reading, so a truncated file reports the field and the offset where it ran out.
class Cursor {
public:
    Cursor(std::span<const std::byte> bytes, const std::string& name)
        : bytes_(bytes)
        , name_(name) {}

    [[nodiscard]] std::size_t offset() const noexcept { return pos_; }
    [[nodiscard]] std::size_t remaining() const noexcept { return bytes_.size() - pos_; }
    [[nodiscard]] bool at_end() const noexcept { return pos_ == bytes_.size(); }

    std::span<const std::byte> take(std::size_t n, const char* what) {
        if (n > remaining()) {
            fail(name_, pos_, short_field(what, n, remaining()));
        }
        std::span<const std::byte> out = bytes_.subspan(pos_, n);
        pos_ += n;
        return out;
    }

    template <typename T>
    T le(const char* what) {
        static_assert(std::numeric_limits<T>::is_integer && !std::numeric_limits<T>::is_signed);
        std::span<const std::byte> raw = take(sizeof(T), what);
        T value = 0;
        for (std::size_t i = sizeof(T); i-- > 0;) {
            value = static_cast<T>((value << 8U) |
                                   static_cast<T>(std::to_integer<std::uint8_t>(raw[i])));
        }
        return value;
    }

private:
    std::span<const std::byte> bytes_;
    const std::string& name_;
    std::size_t pos_ = 0;
};

template <typename T>
void put_le(std::string& out, T value) {
    for (std::size_t i = 0; i < sizeof(T); ++i) {
        out.push_back(static_cast<char>(static_cast<std::uint8_t>(value >> (8U * i))));
    }
}

bool is_space(char c) noexcept {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

std::string_view trim(std::string_view s) noexcept {
    while (!s.empty() && is_space(s.front())) {
        s.remove_prefix(1);
    }
    while (!s.empty() && is_space(s.back())) {
        s.remove_suffix(1);
    }
    return s;
}

/// Strict UTF-8 check (no overlongs, no surrogates, nothing above U+10FFFF). Returns the offset
/// of the first bad byte, or npos.
std::size_t invalid_utf8_at(std::string_view s) noexcept {
    std::size_t i = 0;
    while (i < s.size()) {
        const auto c = static_cast<std::uint8_t>(s[i]);
        std::size_t len = 0;
        std::uint32_t cp = 0;
        std::uint32_t min = 0;
        if (c < 0x80U) {
            ++i;
            continue;
        }
        if ((c & 0xE0U) == 0xC0U) {
            len = 2;
            cp = c & 0x1FU;
            min = 0x80;
        } else if ((c & 0xF0U) == 0xE0U) {
            len = 3;
            cp = c & 0x0FU;
            min = 0x800;
        } else if ((c & 0xF8U) == 0xF0U) {
            len = 4;
            cp = c & 0x07U;
            min = 0x10000;
        } else {
            return i;
        }
        if (len > s.size() - i) {
            return i;
        }
        for (std::size_t k = 1; k < len; ++k) {
            const auto cc = static_cast<std::uint8_t>(s[i + k]);
            if ((cc & 0xC0U) != 0x80U) {
                return i;
            }
            cp = (cp << 6U) | (cc & 0x3FU);
        }
        if (cp < min || cp > 0x10FFFFU || (cp >= 0xD800U && cp <= 0xDFFFU)) {
            return i;
        }
        i += len;
    }
    return std::string_view::npos;
}

/// Parses "key: value" lines. `base` is the file offset of the block, for error messages.
CaptureMetadata parse_metadata(std::string_view text, std::size_t base, const std::string& name) {
    if (const std::size_t bad = invalid_utf8_at(text); bad != std::string_view::npos) {
        fail(name, base + bad, "metadata is not valid UTF-8");
    }
    CaptureMetadata metadata;
    std::size_t pos = 0;
    while (pos < text.size()) {
        std::size_t end = text.find('\n', pos);
        if (end == std::string_view::npos) {
            end = text.size();  // the last line may lack its newline
        }
        const std::string_view line = text.substr(pos, end - pos);
        const std::size_t line_offset = base + pos;
        pos = end + 1;

        const std::string_view stripped = trim(line);
        if (stripped.empty() || stripped.front() == '#') {
            continue;  // blank lines and comments, as in gpsd's .chk headers
        }
        if (line.find('\0') != std::string_view::npos) {
            fail(name, line_offset, "NUL byte in metadata");
        }
        // Split at the first colon only: values such as ISO 8601 times contain colons.
        const std::size_t colon = line.find(':');
        if (colon == std::string_view::npos) {
            fail(name, line_offset, "metadata line without ':'");
        }
        const std::string key(trim(line.substr(0, colon)));
        if (key.empty()) {
            fail(name, line_offset, "metadata line with an empty key");
        }
        if (!metadata.emplace(key, std::string(trim(line.substr(colon + 1)))).second) {
            fail(name, line_offset, "duplicate metadata key '" + key + "'");
        }
    }
    return metadata;
}

/// Throws std::invalid_argument naming the key when a pair cannot be stored so that it reads
/// back unchanged (setup error: the caller built bad metadata).
std::string serialize_metadata(const CaptureMetadata& metadata) {
    std::string text;
    for (const auto& [key, value] : metadata) {
        const std::string_view k = trim(key);
        const std::string_view v = trim(value);
        if (k.empty() || k.front() == '#' ||
            k.find_first_of(std::string_view(":\n\0", 3)) != std::string_view::npos) {
            throw std::invalid_argument("capture metadata key '" + key +
                                        "' is empty, starts with '#' or contains ':', NUL or a "
                                        "newline");
        }
        if (k.size() != key.size() || v.size() != value.size()) {
            throw std::invalid_argument("capture metadata '" + key +
                                        "': leading or trailing whitespace would not round-trip");
        }
        if (v.find_first_of(std::string_view("\n\0", 2)) != std::string_view::npos) {
            throw std::invalid_argument("capture metadata '" + key +
                                        "': value contains a newline or NUL");
        }
        if (invalid_utf8_at(k) != std::string_view::npos ||
            invalid_utf8_at(v) != std::string_view::npos) {
            throw std::invalid_argument("capture metadata '" + key + "' is not valid UTF-8");
        }
        text.append(k);
        text.append(": ");
        text.append(v);
        text.push_back('\n');
    }
    if (text.size() > kMaxMetadataBytes) {
        throw std::invalid_argument("capture metadata exceeds " +
                                    std::to_string(kMaxMetadataBytes) + " bytes");
    }
    return text;
}

}  // namespace

// --- CaptureWriter --------------------------------------------------------------------------

namespace {

/// `dir/rec.cap` -> `dir/rec.N.cap`; a name without an extension (or a dot file such as
/// `.rec`) gets the counter at the end: `rec.N`, `.rec.N`.
std::string numbered_name(const std::string& path, unsigned n) {
    const std::size_t slash = path.rfind('/');
    const std::size_t base = slash == std::string::npos ? 0 : slash + 1;
    const std::size_t dot = path.rfind('.');
    const std::string counter = "." + std::to_string(n);
    if (dot == std::string::npos || dot <= base) {
        return path + counter;
    }
    return path.substr(0, dot) + counter + path.substr(dot);
}

std::string parent_of(const std::string& path) {
    const std::size_t slash = path.rfind('/');
    if (slash == std::string::npos) {
        return ".";
    }
    return slash == 0 ? std::string("/") : path.substr(0, slash);
}

bool is_symlink(const std::string& path) noexcept {
    struct stat st {};
    return ::lstat(path.c_str(), &st) == 0 && S_ISLNK(st.st_mode);
}

/// What to say when a capture cannot be created for a reason other than "the name is taken".
std::string open_error_text(const std::string& path, int err) {
    if (path.empty()) {
        return "cannot create capture: the path is empty";
    }
    switch (err) {
        case ENOENT:
            return "cannot create capture " + path + ": directory " + parent_of(path) +
                   " does not exist";
        case ENOTDIR:
            return "cannot create capture " + path + ": a component of " + parent_of(path) +
                   " is not a directory";
        case EISDIR:
            return "cannot create capture " + path + ": the path names a directory";
        default:
            return "cannot create capture " + path;
    }
}

/// Writes all of `data` unless the OS refuses; `done` tells how much got out. Returns errno or 0.
int write_all(int fd, const char* data, std::size_t size, std::size_t& done) noexcept {
    done = 0;
    while (done < size) {
        const ssize_t n = ::write(fd, data + done, size - done);
        if (n < 0) {
            if (errno == EINTR) {
                continue;
            }
            return errno != 0 ? errno : EIO;
        }
        if (n == 0) {
            return EIO;  // a regular file never does this; do not spin if it does
        }
        done += static_cast<std::size_t>(n);
    }
    return 0;
}

std::uint32_t read_le32(const std::string& s, std::size_t at) noexcept {
    std::uint32_t v = 0;
    for (std::size_t i = 4; i-- > 0;) {
        v = (v << 8U) | static_cast<std::uint8_t>(s[at + i]);
    }
    return v;
}

}  // namespace

CaptureWriter::~CaptureWriter() {
    close();
}

CaptureWriter::CaptureWriter(CaptureWriter&& other) noexcept
    : fd_(std::exchange(other.fd_, -1))
    , path_(std::move(other.path_))
    , buffer_(std::move(other.buffer_))
    , oldest_(other.oldest_)
    , committed_(other.committed_)
    , max_age_(other.max_age_)
    , failure_(std::move(other.failure_))
    , failure_code_(other.failure_code_) {
    other.buffer_.clear();
}

CaptureWriter& CaptureWriter::operator=(CaptureWriter&& other) noexcept {
    if (this != &other) {
        close();
        fd_ = std::exchange(other.fd_, -1);
        path_ = std::move(other.path_);
        buffer_ = std::move(other.buffer_);
        other.buffer_.clear();
        oldest_ = other.oldest_;
        committed_ = other.committed_;
        max_age_ = other.max_age_;
        failure_ = std::move(other.failure_);
        failure_code_ = other.failure_code_;
    }
    return *this;
}

CaptureFileChoice CaptureWriter::open(const std::string& path, const CaptureMetadata& metadata) {
    const std::string text = serialize_metadata(metadata);  // validate before touching the file
    close();
    path_.clear();
    buffer_.clear();
    committed_ = 0;
    failure_.clear();
    failure_code_.clear();

    CaptureFileChoice choice;
    choice.requested = path;
    std::string candidate = path;
    int fd = -1;
    unsigned counter = 0;
    while (true) {
        // O_EXCL: never an existing file, and with O_CREAT a symbolic link (even a dangling
        // one) at the name is "exists", not followed. O_NOFOLLOW says the same again.
        fd = ::open(candidate.c_str(),
                    O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC,
                    S_IRUSR | S_IWUSR | S_IRGRP);
        if (fd >= 0) {
            break;
        }
        const int err = errno;
        if (err == EINTR) {
            continue;
        }
        if (err != EEXIST && err != ELOOP) {
            throw std::system_error(err, std::generic_category(), open_error_text(candidate, err));
        }
        choice.skipped.push_back(candidate);
        if (is_symlink(candidate)) {
            choice.skipped_symlinks.push_back(candidate);
        }
        if (counter == kMaxNameCounter) {
            throw std::system_error(EEXIST,
                                    std::generic_category(),
                                    "cannot create capture " + path + ": it and " +
                                        numbered_name(path, 1) + " to " +
                                        numbered_name(path, kMaxNameCounter) +
                                        " all exist (existing files are never overwritten)");
        }
        candidate = numbered_name(path, ++counter);
    }

    std::string header(kMagic.begin(), kMagic.end());
    put_le<std::uint16_t>(header, kVersion);
    put_le<std::uint16_t>(header, 0);
    put_le<std::uint32_t>(header, static_cast<std::uint32_t>(text.size()));
    header += text;
    std::size_t done = 0;
    if (const int err = write_all(fd, header.data(), header.size(), done); err != 0) {
        ::close(fd);
        ::unlink(candidate.c_str());  // ours (O_EXCL) and useless without its header
        throw std::system_error(err, std::generic_category(), "cannot write capture " + candidate);
    }
    fd_ = fd;
    path_ = candidate;
    committed_ = header.size();
    choice.path = candidate;
    return choice;
}

void CaptureWriter::append(Direction direction,
                           std::chrono::nanoseconds time,
                           std::span<const std::byte> bytes,
                           std::error_code& ec) noexcept {
    ec.clear();
    if (fd_ < 0) {
        ec = failure_code_ ? failure_code_ : std::make_error_code(std::errc::bad_file_descriptor);
        return;
    }
    if (direction != Direction::FromDevice && direction != Direction::ToDevice) {
        ec = std::make_error_code(std::errc::invalid_argument);
        return;
    }
    if (time.count() < 0) {
        ec = std::make_error_code(std::errc::invalid_argument);
        return;
    }
    if (bytes.size() > std::numeric_limits<std::uint32_t>::max()) {
        ec = std::make_error_code(std::errc::value_too_large);
        return;
    }
    const std::size_t record_size = kRecordHeaderSize + bytes.size();
    if (!buffer_.empty() && buffer_.size() + record_size > kFlushBytes) {
        write_out(ec);
        if (ec) {
            return;
        }
    }
    try {
        // Reserve first: once it succeeded nothing below can throw, so the buffer only ever
        // holds whole records.
        buffer_.reserve(buffer_.size() + record_size);
    } catch (...) {
        ec = std::make_error_code(std::errc::not_enough_memory);
        return;
    }
    const Clock::time_point now = Clock::now();
    if (buffer_.empty()) {
        oldest_ = now;
    }
    put_le<std::uint8_t>(buffer_, static_cast<std::uint8_t>(direction));
    put_le<std::uint64_t>(buffer_, static_cast<std::uint64_t>(time.count()));
    put_le<std::uint32_t>(buffer_, static_cast<std::uint32_t>(bytes.size()));
    for (const std::byte b : bytes) {
        buffer_.push_back(static_cast<char>(std::to_integer<std::uint8_t>(b)));
    }
    if (buffer_.size() >= kFlushBytes || now - oldest_ >= max_age_) {
        write_out(ec);
    }
}

void CaptureWriter::write_out(std::error_code& ec) noexcept {
    ec.clear();
    if (buffer_.empty()) {
        return;
    }
    if (fd_ < 0) {
        ec = failure_code_ ? failure_code_ : std::make_error_code(std::errc::bad_file_descriptor);
        return;
    }
    std::size_t done = 0;
    if (const int err = write_all(fd_, buffer_.data(), buffer_.size(), done); err != 0) {
        fail(err, done);
        ec = failure_code_;
        return;
    }
    committed_ += buffer_.size();
    buffer_.clear();
}

void CaptureWriter::fail(int err, std::size_t written_of_buffer) noexcept {
    // The buffer holds whole records: find the last one that got out entirely.
    std::size_t keep = 0;
    while (keep + kRecordHeaderSize <= buffer_.size()) {
        const std::size_t end = keep + kRecordHeaderSize + read_le32(buffer_, keep + 9);
        if (end > written_of_buffer) {
            break;
        }
        keep = end;
    }
    const std::uint64_t boundary = committed_ + keep;
    const std::size_t lost = buffer_.size() - keep;
    std::string cut;
    if (written_of_buffer > keep) {
        // Part of a record reached the file: take it off again so the file ends on a record.
        int terr = 0;
        while (::ftruncate(fd_, static_cast<off_t>(boundary)) != 0) {
            if (errno != EINTR) {
                terr = errno;
                break;
            }
        }
        if (terr != 0) {
            cut = "; removing the partial record failed (" +
                  std::error_code(terr, std::generic_category()).message() +
                  "): the file ends mid-record";
        }
    }
    failure_code_ = std::error_code(err, std::generic_category());
    try {
        failure_ = failure_code_.message() + "; the file ends at byte " + std::to_string(boundary) +
                   ", after the last complete record (" + std::to_string(lost) +
                   " bytes not written)" + cut;
    } catch (...) {
        failure_ = "write failed";  // short enough for the small-string buffer
    }
    committed_ = boundary;
    buffer_.clear();
    release();
}

void CaptureWriter::release() noexcept {
    if (fd_ >= 0) {
        ::close(fd_);
        fd_ = -1;
    }
}

void CaptureWriter::flush(std::error_code& ec) noexcept {
    write_out(ec);
}

void CaptureWriter::flush() noexcept {
    std::error_code ec;
    write_out(ec);
}

void CaptureWriter::close(std::error_code& ec) noexcept {
    ec.clear();
    if (fd_ < 0) {
        buffer_.clear();
        return;
    }
    write_out(ec);
    if (fd_ >= 0 && ::close(std::exchange(fd_, -1)) != 0 && !ec && errno != EINTR) {
        ec = std::error_code(errno, std::generic_category());
    }
}

void CaptureWriter::close() noexcept {
    std::error_code ec;
    close(ec);
}

// --- Capture ----------------------------------------------------------------------------------

bool is_raw_capture(std::span<const std::byte> head) noexcept {
    // A raw dump (cat /dev/ttyACM0 > x.bin) or an empty file: no capture magic at the start.
    // Receiver output never starts with "ZSTA...".
    const std::size_t magic_len = std::min(head.size(), kMagic.size());
    const bool magic_prefix =
        std::equal(head.begin(),
                   head.begin() + static_cast<std::ptrdiff_t>(magic_len),
                   kMagic.begin(),
                   [](std::byte b, char c) { return std::to_integer<char>(b) == c; });
    return head.empty() || !magic_prefix;
}

Capture Capture::load(const std::string& path, TailPolicy tail) {
    // ifstream "opens" a directory and then reads nothing, which would look like an empty raw
    // capture.
    if (std::error_code dir_ec; std::filesystem::is_directory(path, dir_ec)) {
        throw std::system_error(EISDIR, std::generic_category(), "cannot read capture " + path);
    }
    errno = 0;
    std::ifstream in(path, std::ios::binary);
    if (!in.is_open()) {
        const int err = errno != 0 ? errno : ENOENT;
        throw std::system_error(err, std::generic_category(), "cannot open capture " + path);
    }
    // Read in chunks with a cap, so that pointing the tool at a device node or a huge file
    // fails cleanly instead of exhausting memory. A regular file's size is reserved up front:
    // growing the vector byte by byte cost a copy and a page fault per page for every doubling
    // (a third of zstar-replay's time on a one-hour recording).
    std::vector<std::byte> bytes;
    if (std::error_code size_ec; std::filesystem::is_regular_file(path, size_ec)) {
        const auto size = std::filesystem::file_size(path, size_ec);
        if (!size_ec && size <= kMaxFileBytes) {
            bytes.reserve(static_cast<std::size_t>(size));
        }
    }
    std::array<char, 64 * 1024> chunk{};
    while (in) {
        in.read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
        const auto got = static_cast<std::size_t>(in.gcount());
        if (bytes.size() + got > kMaxFileBytes) {
            fail(path,
                 kMaxFileBytes,
                 "file is larger than the " + std::to_string(kMaxFileBytes >> 20U) + " MiB limit");
        }
        const auto* first = reinterpret_cast<const std::byte*>(chunk.data());
        bytes.insert(bytes.end(), first, first + got);
    }
    if (in.bad()) {
        const int err = errno != 0 ? errno : EIO;
        throw std::system_error(err, std::generic_category(), "cannot read capture " + path);
    }
    if (is_raw_capture(bytes)) {
        // The whole file is the one record: moved into it, not copied.
        Capture capture;
        capture.raw = true;
        if (!bytes.empty()) {
            capture.records.push_back(
                {Direction::FromDevice, std::chrono::nanoseconds{0}, std::move(bytes)});
        }
        return capture;
    }
    return parse(bytes, path, tail);
}

Capture Capture::parse(std::span<const std::byte> bytes, const std::string& name, TailPolicy tail) {
    Capture capture;
    if (is_raw_capture(bytes)) {
        // A raw dump (cat /dev/ttyACM0 > x.bin): receiver output with no timing. An empty file
        // is an empty raw capture.
        capture.raw = true;
        if (!bytes.empty()) {
            capture.records.push_back(
                {Direction::FromDevice, std::chrono::nanoseconds{0}, {bytes.begin(), bytes.end()}});
        }
        return capture;
    }
    Cursor cur(bytes, name);
    cur.take(kMagic.size(), "magic");
    capture.version = cur.le<std::uint16_t>("header version");
    if (capture.version != kVersion) {
        fail(name, cur.offset() - 2, "unknown capture version " + std::to_string(capture.version));
    }
    if (const auto reserved = cur.le<std::uint16_t>("header reserved field"); reserved != 0) {
        fail(name, cur.offset() - 2, "reserved header field is " + std::to_string(reserved));
    }
    const auto meta_len = cur.le<std::uint32_t>("metadata length");
    if (meta_len > kMaxMetadataBytes) {
        fail(name,
             cur.offset() - 4,
             "metadata length " + std::to_string(meta_len) + " exceeds the limit of " +
                 std::to_string(kMaxMetadataBytes));
    }
    const std::size_t meta_offset = cur.offset();
    const std::span<const std::byte> meta = cur.take(meta_len, "metadata");
    std::string text(meta.size(), '\0');
    std::transform(meta.begin(), meta.end(), text.begin(), [](std::byte b) {
        return static_cast<char>(std::to_integer<std::uint8_t>(b));
    });
    capture.metadata = parse_metadata(text, meta_offset, name);
    static_assert(kHeaderSize == 16);

    // Records. A file that ends inside the last one (a crash, a full disk, a copy in
    // progress) keeps the complete records before it (TailPolicy::Accept); what bytes there
    // are of the cut record are still checked, so damage is an error wherever it is.
    while (!cur.at_end()) {
        const std::size_t record_offset = cur.offset();
        const auto cut_short = [&](std::size_t field_offset, const std::string& what) {
            if (tail == TailPolicy::Strict) {
                fail(name, field_offset, what);
            }
            capture.truncated_tail =
                TruncatedTail{record_offset, bytes.size() - record_offset, what};
        };
        const auto dir = cur.le<std::uint8_t>("record direction");
        if (dir > static_cast<std::uint8_t>(Direction::ToDevice)) {
            fail(name, record_offset, "invalid record direction " + std::to_string(dir));
        }
        if (cur.remaining() < sizeof(std::uint64_t)) {
            cut_short(cur.offset(), short_field("record time", 8, cur.remaining()));
            break;
        }
        const auto time_ns = cur.le<std::uint64_t>("record time");
        if (time_ns > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
            fail(name, record_offset + 1, "record time out of range");
        }
        if (cur.remaining() < sizeof(std::uint32_t)) {
            cut_short(cur.offset(), short_field("record length", 4, cur.remaining()));
            break;
        }
        const auto len = cur.le<std::uint32_t>("record length");
        if (len > cur.remaining()) {
            const std::string what = "truncated record: length " + std::to_string(len) +
                                     " runs past the end of the file (" +
                                     std::to_string(cur.remaining()) + " bytes left)";
            if (len > kMaxFileBytes) {
                // No capture this reader accepts could hold it: a damaged length, not a cut.
                fail(name,
                     record_offset + 9,
                     what + " and past the " + std::to_string(kMaxFileBytes >> 20U) +
                         " MiB a capture may hold: damaged record");
            }
            cut_short(record_offset + 9, what);
            break;
        }
        const std::span<const std::byte> payload = cur.take(len, "record bytes");
        capture.records.push_back({static_cast<Direction>(dir),
                                   std::chrono::nanoseconds{static_cast<std::int64_t>(time_ns)},
                                   {payload.begin(), payload.end()}});
    }
    return capture;
}

std::string Capture::truncation_warning(const std::string& name) const {
    if (!truncated_tail) {
        return {};
    }
    const TruncatedTail& t = *truncated_tail;
    return name + ": last record truncated at byte offset " + std::to_string(t.offset) +
           ": ignored the last " + std::to_string(t.bytes) + (t.bytes == 1 ? " byte" : " bytes") +
           " (" + t.reason + "); using the " + std::to_string(records.size()) +
           (records.size() == 1 ? " complete record" : " complete records") + " before it";
}

std::vector<std::byte> Capture::device_bytes() const {
    std::vector<std::byte> out;
    for (const CaptureRecord& r : records) {
        if (r.direction == Direction::FromDevice) {
            out.insert(out.end(), r.bytes.begin(), r.bytes.end());
        }
    }
    return out;
}

}  // namespace zstar::driver
