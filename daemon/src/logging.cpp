// Logging set-up: the loop hands each line to spdlog's log thread; only that thread writes to
// stderr, and never for long.
#include "logging.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <mutex>
#include <stdexcept>
#include <string_view>

#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <spdlog/async.h>
#include <spdlog/cfg/env.h>
#include <spdlog/details/log_msg.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

namespace zstar::daemon {
namespace {

/// Lines queued for the log thread. When stderr takes nothing (a stalled journald, a pager
/// that is not reading) the queue fills and the oldest lines go first (counted); the loop never
/// waits. spdlog allocates the queue whole, about 350 bytes a line: 256 lines cost 0.09 MiB of
/// RSS (1024 cost 0.35 MiB, which took zstard over 5 MiB) and hold more than the rate-limited
/// info-level log makes in the second the log thread may wait.
constexpr std::size_t kQueuedLines = 256;
/// How long the log thread waits for stderr to take a line before it starts dropping lines.
/// Once it has given up it waits no more until a line goes through, so that draining the
/// queue at exit takes no longer than this.
constexpr int kStuckWaitMs = 1000;
/// At most this much per write: a pipe or a Unix stream socket that polls writable takes it
/// without blocking (a pipe has a free 4 KiB slot; a socket has 3/4 of its buffer free).
constexpr std::size_t kWriteChunk = 4096;
/// A tty polls writable with 256 bytes of room (its output stopped by Ctrl-S fills it).
constexpr std::size_t kTtyWriteChunk = 256;

/// stderr for every logger, written only from the log thread, each write after a bounded
/// wait (poll) for room; lines it could not write are counted and reported once it can.
class BoundedStderrSink final : public spdlog::sinks::base_sink<std::mutex> {
public:
    /// `pool`: the log thread's pool, alive as long as the thread runs this sink.
    explicit BoundedStderrSink(spdlog::details::thread_pool* pool)
        : pool_(pool)
        , colour_(::isatty(STDERR_FILENO) == 1)
        , chunk_(colour_ ? kTtyWriteChunk : kWriteChunk) {}

protected:
    void sink_it_(const spdlog::details::log_msg& msg) override {
        spdlog::memory_buf_t text;
        formatter_->format(msg, text);
        std::string_view line(text.data(), text.size());
        if (colour_ && msg.color_range_end > msg.color_range_start) {
            coloured_.clear();
            coloured_.append(line.substr(0, msg.color_range_start));
            coloured_.append(colour_of(msg.level));
            coloured_.append(
                line.substr(msg.color_range_start, msg.color_range_end - msg.color_range_start));
            coloured_.append("\033[m");
            coloured_.append(line.substr(msg.color_range_end));
            line = coloured_;
        }
        // Lines the full queue lost, besides those this sink could not write. Through the
        // pool itself, never spdlog's registry: spdlog::shutdown() joins this thread under the
        // registry's lock, and a queued line that asked the registry then would deadlock.
        const std::size_t overruns = pool_ != nullptr ? pool_->overrun_counter() : overruns_;
        dropped_ += overruns - overruns_;
        overruns_ = overruns;
        if (dropped_ > 0) {
            const std::string note = "zstard: " + std::to_string(dropped_) +
                                     " log line(s) dropped: stderr took nothing for a while\n";
            if (!write_bounded(note)) {
                ++dropped_;
                return;
            }
            dropped_ = 0;
        }
        if (!write_bounded(line)) {
            ++dropped_;
        }
    }

    void flush_() override {}

private:
    static std::string_view colour_of(spdlog::level::level_enum level) {
        switch (level) {
            case spdlog::level::trace:
            case spdlog::level::debug:
                return "\033[36m";
            case spdlog::level::info:
                return "\033[32m";
            case spdlog::level::warn:
                return "\033[33m\033[1m";
            default:
                return "\033[31m\033[1m";
        }
    }

    /// The whole of `data`, or false once stderr took nothing for kStuckWaitMs (or, after
    /// that, at once). A line cut by that is finished with a newline when stderr recovers.
    bool write_bounded(std::string_view data) {
        if (cut_) {
            cut_ = false;
            if (!write_bounded("\n")) {
                cut_ = true;
                return false;
            }
        }
        while (!data.empty()) {
            pollfd p{STDERR_FILENO, POLLOUT, 0};
            const int ready = ::poll(&p, 1, stuck_ ? 0 : kStuckWaitMs);
            if (ready < 0 && errno == EINTR) {
                continue;
            }
            if (ready <= 0 || (p.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0) {
                stuck_ = true;
                return false;
            }
            const ssize_t n = ::write(STDERR_FILENO, data.data(), std::min(data.size(), chunk_));
            if (n < 0 && errno == EINTR) {
                continue;
            }
            if (n <= 0) {
                stuck_ = true;
                return false;
            }
            stuck_ = false;
            cut_ = static_cast<std::size_t>(n) < data.size();
            data.remove_prefix(static_cast<std::size_t>(n));
        }
        cut_ = false;
        return true;
    }

    spdlog::details::thread_pool* pool_;
    bool colour_;
    std::size_t chunk_;         ///< the most one write may take without blocking
    bool stuck_ = false;        ///< the last wait timed out: do not wait again until a write works
    bool cut_ = false;          ///< a line was written in part
    std::size_t dropped_ = 0;   ///< lines lost and not yet reported
    std::size_t overruns_ = 0;  ///< the queue's overrun count already in dropped_
    std::string coloured_;
};

/// The log thread and the one sink all loggers share, made once. The pool is ours, not
/// spdlog's registry's (see sink_it_); every signal is blocked in its thread (they belong to
/// the loop's signal_set).
struct LogThread {
    std::shared_ptr<spdlog::details::thread_pool> pool;
    std::shared_ptr<BoundedStderrSink> sink;
};

LogThread& log_thread() {
    static LogThread thread = [] {
        LogThread t;
        t.pool = std::make_shared<spdlog::details::thread_pool>(
            kQueuedLines,
            1,
            [] {
                sigset_t all;
                sigfillset(&all);
                pthread_sigmask(SIG_BLOCK, &all, nullptr);
            },
            [] {});
        t.sink = std::make_shared<BoundedStderrSink>(t.pool.get());
        return t;
    }();
    return thread;
}

}  // namespace

bool is_log_level(const std::string& level) {
    static const char* const kLevels[] = {
        "trace", "debug", "info", "warn", "warning", "error", "critical", "off"};
    for (const char* l : kLevels) {
        if (level == l) {
            return true;
        }
    }
    return false;
}

std::shared_ptr<spdlog::logger> make_logger(const std::string& name, const std::string& level) {
    if (!is_log_level(level)) {
        throw std::invalid_argument("--log-level: '" + level +
                                    "' is not trace, debug, info, warn, error or off");
    }
    if (auto existing = spdlog::get(name)) {
        return existing;
    }
    LogThread& thread = log_thread();
    auto logger = std::make_shared<spdlog::async_logger>(
        name, thread.sink, thread.pool, spdlog::async_overflow_policy::overrun_oldest);
    // journald stamps and colours lines itself; interactively a timestamp helps.
    const bool journal = std::getenv("JOURNAL_STREAM") != nullptr;
    logger->set_pattern(journal ? "%^%l%$ [%n] %v" : "%Y-%m-%d %H:%M:%S.%e %^%l%$ [%n] %v");
    logger->set_level(spdlog::level::from_str(level == "warning" ? "warn" : level));
    spdlog::register_logger(logger);
    spdlog::cfg::load_env_levels();  // SPDLOG_LEVEL=driver=debug,... wins
    return logger;
}

void set_log_level(const std::string& level) {
    if (!is_log_level(level)) {
        throw std::invalid_argument("log level '" + level + "'");
    }
    const auto l = spdlog::level::from_str(level == "warning" ? "warn" : level);
    spdlog::apply_all([l](const std::shared_ptr<spdlog::logger>& logger) { logger->set_level(l); });
    spdlog::cfg::load_env_levels();
}

void stop_logging() noexcept {
    // The loggers go first (their lines are queued already); the pool's destructor then has
    // the thread write what is queued, each line within the sink's bound, and joins it.
    spdlog::drop_all();
    log_thread().pool.reset();
}

}  // namespace zstar::daemon
