// The default socket path from the environment.
#include "zstar/proto/socket_path.hpp"

#include <cstdlib>
#include <string>
#include <string_view>

namespace zstar::proto {

std::string default_socket_path(SocketUser user) {
    const char* name = user == SocketUser::Client ? "ZSTARD_SOCKET" : "RUNTIME_DIRECTORY";
    const char* value = std::getenv(name);
    if (value == nullptr || *value == '\0') {
        return std::string(kDefaultSocketPath);
    }
    if (user == SocketUser::Client) {
        return value;
    }
    const std::string_view dirs(value);
    return std::string(dirs.substr(0, dirs.find(':'))) + "/zstard.sock";
}

}  // namespace zstar::proto
