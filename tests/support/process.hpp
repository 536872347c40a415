// A child process for integration tests (zstard, zstar-fake, example clients): spawned with
// posix_spawnp, stdout and stderr into one file, SIGKILL and reaped on destruction.
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include <sys/types.h>

namespace zstar::test {

/// A child process; SIGKILL on destruction if still running.
class Process {
public:
    /// `extra_env` ("NAME=value") is added to this process's environment for the child.
    /// `stdin_fd` >= 0 becomes the child's standard input (else it inherits this process's).
    explicit Process(std::vector<std::string> argv,
                     const std::string& output = "/dev/null",
                     std::vector<std::string> extra_env = {},
                     int stdin_fd = -1);
    ~Process();
    Process(const Process&) = delete;
    Process& operator=(const Process&) = delete;
    [[nodiscard]] bool started() const { return pid_ > 0; }
    [[nodiscard]] pid_t pid() const { return pid_; }
    void signal(int sig) const;
    /// Exit code (or 128 + signal) if the process ends within `timeout`.
    std::optional<int> wait(std::chrono::milliseconds timeout);

private:
    pid_t pid_ = -1;
    bool exited_ = false;
    int code_ = 0;
};

/// The whole content of a file ("" if it cannot be read).
std::string slurp(const std::string& path);

}  // namespace zstar::test
