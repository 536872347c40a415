// Capture files: raw receiver bytes in both directions with monotonic timestamps (FORMAT in
// driver/CAPTURE.md). A file without the capture magic is read as raw receiver output.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <system_error>
#include <vector>

namespace zstar::driver {

enum class Direction : std::uint8_t {
    FromDevice = 0,  ///< bytes the receiver sent (rx)
    ToDevice = 1,    ///< bytes the host wrote (tx)
};

struct CaptureRecord {
    Direction direction = Direction::FromDevice;
    std::chrono::nanoseconds time{0};  ///< monotonic time since the capture started
    std::vector<std::byte> bytes;
};

/// Metadata, gpsd-style key: value pairs (device, firmware, rate_hz, recorded, notes ...).
using CaptureMetadata = std::map<std::string, std::string>;

/// Where CaptureWriter::open put the capture, and why that name (driver/CAPTURE.md, "A new
/// file, never an existing one").
struct CaptureFileChoice {
    std::string requested;  ///< the path asked for
    std::string path;       ///< the file actually created (== requested unless it existed)
    /// Names tried before `path` because something was there (files, directories, symbolic
    /// links: never followed, never modified), in order.
    std::vector<std::string> skipped;
    /// Those of `skipped` that were symbolic links.
    std::vector<std::string> skipped_symlinks;
};

/// Writes a capture through a file descriptor, never over an existing file, in whole records.
///
/// - open() creates a new file (O_CREAT|O_EXCL|O_NOFOLLOW|O_CLOEXEC, mode 0640 before the
///   umask). If the path exists (a symbolic link included: it is not followed), it tries
///   `stem.1.ext`, `stem.2.ext` ... up to `kMaxNameCounter`, then throws. Setup errors (missing
///   directory, EACCES, metadata that would not round-trip) throw.
/// - append() buffers whole records. The buffer is written out when its oldest byte is
///   `max_buffer_age()` old (checked on every append) or it holds `kFlushBytes`; flush() writes
///   it out at once. Without a caller-driven flush (Receiver's timer) bytes can wait for the
///   next append.
/// - A write error (ENOSPC, EFBIG, EIO ...) cuts the file back to the end of the last complete
///   record (ftruncate), closes it and reports the error; the writer is then `failed()` and
///   `failure()` says what happened. append()/flush() never throw.
class CaptureWriter {
public:
    using Clock = std::chrono::steady_clock;
    /// Highest counter tried by open() (`rec.999.cap`) before giving up.
    static constexpr unsigned kMaxNameCounter = 999;
    /// Buffer size at which append() writes out regardless of age.
    static constexpr std::size_t kFlushBytes = 64 * 1024;
    /// Default age bound of buffered bytes (kill -9 loses at most this much).
    static constexpr std::chrono::milliseconds kDefaultMaxBufferAge{500};

    CaptureWriter() = default;
    ~CaptureWriter();
    CaptureWriter(const CaptureWriter&) = delete;
    CaptureWriter& operator=(const CaptureWriter&) = delete;
    CaptureWriter(CaptureWriter&& other) noexcept;
    CaptureWriter& operator=(CaptureWriter&& other) noexcept;

    /// Closes any open file first, then creates a new capture by the no-clobber rule and writes
    /// its header. Throws std::system_error naming the path (std::invalid_argument naming the
    /// key for metadata it cannot store faithfully; checked before any file is created).
    CaptureFileChoice open(const std::string& path, const CaptureMetadata& metadata);
    /// Buffers one record; may write the buffer out (age or size bound). On a write failure the
    /// file is cut back to a record boundary and closed, and `ec` says why.
    void append(Direction direction,
                std::chrono::nanoseconds time,
                std::span<const std::byte> bytes,
                std::error_code& ec) noexcept;
    /// Writes the buffer out now (no fsync). On failure as append().
    void flush(std::error_code& ec) noexcept;
    /// As flush(ec), ignoring the result (failed() / failure() still tell).
    void flush() noexcept;
    /// Flushes and closes. Harmless when closed.
    void close(std::error_code& ec) noexcept;
    void close() noexcept;

    [[nodiscard]] bool is_open() const noexcept { return fd_ >= 0; }
    /// Bytes are waiting in the buffer.
    [[nodiscard]] bool dirty() const noexcept { return !buffer_.empty(); }
    /// The last file opened ("" before the first open), still known after close or failure.
    [[nodiscard]] const std::string& path() const noexcept { return path_; }
    /// Bytes in the file (header included) written out so far: always a record boundary.
    [[nodiscard]] std::uint64_t bytes_written() const noexcept { return committed_; }
    /// Bytes buffered and not yet written out.
    [[nodiscard]] std::size_t bytes_buffered() const noexcept { return buffer_.size(); }
    /// A write failed and the file was closed; failure() describes it.
    [[nodiscard]] bool failed() const noexcept { return !failure_.empty(); }
    [[nodiscard]] const std::string& failure() const noexcept { return failure_; }
    [[nodiscard]] const std::error_code& failure_code() const noexcept { return failure_code_; }

    void set_max_buffer_age(std::chrono::nanoseconds age) noexcept { max_age_ = age; }
    [[nodiscard]] std::chrono::nanoseconds max_buffer_age() const noexcept { return max_age_; }

private:
    void write_out(std::error_code& ec) noexcept;
    void fail(int err, std::size_t written_of_buffer) noexcept;
    void release() noexcept;

    int fd_ = -1;
    std::string path_;
    std::string buffer_;           ///< whole records only
    Clock::time_point oldest_{};   ///< when the first byte now in buffer_ was appended
    std::uint64_t committed_ = 0;  ///< file size: end of the last complete record
    std::chrono::nanoseconds max_age_ = kDefaultMaxBufferAge;
    std::string failure_;
    std::error_code failure_code_;
};

/// What Capture::load/parse do with a last record cut short (a crash, a full disk, a copy in
/// progress).
enum class TailPolicy : std::uint8_t {
    Accept,  ///< keep the complete records before it and report it in Capture::truncated_tail
    Strict,  ///< throw Errc::BadCapture, as for any other malformed capture
};

/// The incomplete last record that Capture::load/parse left out (TailPolicy::Accept).
struct TruncatedTail {
    std::size_t offset = 0;  ///< file offset where the incomplete record starts
    std::size_t bytes = 0;   ///< bytes ignored, from `offset` to the end of the file
    std::string reason;      ///< what was cut ("truncated record length: need 4 bytes, ...")
};

/// True when `head`, a file's first bytes (at least 8 unless the file is shorter), is not the
/// start of a capture: a raw dump of receiver output, or an empty file. A file that starts like
/// the capture magic but is too short is a truncated capture, not a raw dump.
[[nodiscard]] bool is_raw_capture(std::span<const std::byte> head) noexcept;

/// Reads a whole capture or raw file into memory (captures are small). Throws
/// std::system_error (Errc::BadCapture or the OS error) naming the file and the offset.
struct Capture {
    /// The largest file load() reads (a capture is seconds long; a raw hour is 4.8 MB).
    static constexpr std::size_t kMaxFileBytes = std::size_t{256} << 20U;

    bool raw = false;  ///< the file had no capture magic: one FromDevice record, time 0
    std::uint16_t version = 0;
    CaptureMetadata metadata;
    std::vector<CaptureRecord> records;
    /// Set when the file ends inside a record and the policy was Accept: `records` holds the
    /// complete ones before it. A damaged record (bad direction, time out of range, a length
    /// that no readable file could hold) is an error wherever it is.
    std::optional<TruncatedTail> truncated_tail;

    static Capture load(const std::string& path, TailPolicy tail = TailPolicy::Accept);
    /// Parses bytes already in memory (`name` is used in error messages).
    static Capture parse(std::span<const std::byte> bytes,
                         const std::string& name,
                         TailPolicy tail = TailPolicy::Accept);
    /// Concatenation of all FromDevice bytes, in order.
    [[nodiscard]] std::vector<std::byte> device_bytes() const;
    /// The one-line warning tools print for a truncated tail ("" if there is none), e.g.
    /// "x.cap: last record truncated at byte offset 1234: ignored the last 7 bytes (...); using
    /// the 85 complete records before it".
    [[nodiscard]] std::string truncation_warning(const std::string& name) const;
};

}  // namespace zstar::driver
