// default_socket_path(): which environment variable moves the socket, for clients and for zstard.
#include "zstar/proto/socket_path.hpp"

#include <cstdlib>
#include <optional>
#include <string>

#include <gtest/gtest.h>

namespace zstar::proto {
namespace {

/// Sets (or, with nullopt, unsets) an environment variable for the scope, then restores it.
class ScopedEnv {
public:
    ScopedEnv(const char* name, const std::optional<std::string>& value)
        : name_(name) {
        if (const char* old = std::getenv(name)) {
            old_ = old;
        }
        set(value);
    }
    ~ScopedEnv() { set(old_); }
    ScopedEnv(const ScopedEnv&) = delete;
    ScopedEnv& operator=(const ScopedEnv&) = delete;

private:
    void set(const std::optional<std::string>& value) {
        if (value) {
            ::setenv(name_, value->c_str(), 1);
        } else {
            ::unsetenv(name_);
        }
    }

    const char* name_;
    std::optional<std::string> old_;
};

TEST(ProtoSocketPathTest, WithoutEnvironmentBothUseTheSystemSocket) {
    const ScopedEnv socket("ZSTARD_SOCKET", std::nullopt);
    const ScopedEnv runtime("RUNTIME_DIRECTORY", std::nullopt);
    EXPECT_EQ(default_socket_path(), "/run/zstard/zstard.sock");
    EXPECT_EQ(default_socket_path(SocketUser::Client), kDefaultSocketPath);
    EXPECT_EQ(default_socket_path(SocketUser::Daemon), kDefaultSocketPath);
}

TEST(ProtoSocketPathTest, ClientsReadZstardSocketOnly) {
    const ScopedEnv runtime("RUNTIME_DIRECTORY", "/run/some-other-unit");
    {
        const ScopedEnv socket("ZSTARD_SOCKET", "/tmp/test/zstard.sock");
        EXPECT_EQ(default_socket_path(), "/tmp/test/zstard.sock");
    }
    {
        const ScopedEnv socket("ZSTARD_SOCKET", "");
        EXPECT_EQ(default_socket_path(), kDefaultSocketPath);
    }
    const ScopedEnv socket("ZSTARD_SOCKET", std::nullopt);
    EXPECT_EQ(default_socket_path(SocketUser::Client), kDefaultSocketPath);
}

TEST(ProtoSocketPathTest, TheDaemonReadsTheFirstRuntimeDirectoryOnly) {
    const ScopedEnv socket("ZSTARD_SOCKET", "/tmp/client-only.sock");
    {
        const ScopedEnv runtime("RUNTIME_DIRECTORY", "/run/zstard");
        EXPECT_EQ(default_socket_path(SocketUser::Daemon), "/run/zstard/zstard.sock");
    }
    {
        const ScopedEnv runtime("RUNTIME_DIRECTORY", "/run/zstard-ci:/run/other");
        EXPECT_EQ(default_socket_path(SocketUser::Daemon), "/run/zstard-ci/zstard.sock");
    }
    {
        const ScopedEnv runtime("RUNTIME_DIRECTORY", "");
        EXPECT_EQ(default_socket_path(SocketUser::Daemon), kDefaultSocketPath);
    }
    const ScopedEnv runtime("RUNTIME_DIRECTORY", std::nullopt);
    EXPECT_EQ(default_socket_path(SocketUser::Daemon), kDefaultSocketPath);
}

}  // namespace
}  // namespace zstar::proto
