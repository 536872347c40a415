// `zstarctl igtl-check HOST PORT`: connects to an OpenIGTLink server (zstard's, or any other)
// as a navigation client would, asks for its status and capabilities, and prints the devices
// and messages it receives, with a verdict. Messages are decoded by Debian's OpenIGTLink
// library; the socket is plain POSIX so that every wait has a deadline and Ctrl-C works.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "commands.hpp"

namespace zstar::ctl {

struct IgtlCheckOptions {
    std::string host = "127.0.0.1";
    std::uint16_t port = 18944;
    double duration_s = 5.0;  ///< listen this long, then summarise
    double connect_timeout_s = 3.0;
    bool requests = true;         ///< send GET_STATUS and GET_CAPABIL first
    std::optional<int> tdata_ms;  ///< send STT_TDATA with this resolution
    bool quiet = false;           ///< summary only
    double print_rate_hz = 2.0;   ///< TRANSFORM/TDATA lines per device and second
};

/// Exit codes: 0 messages arrived (and STATUS, if one came, is OK); 1 cannot connect (or
/// bad host); 3 connected, but nothing arrived in the time, or the connection broke; 4 the
/// server reports a non-OK STATUS (e.g. no receiver) at the end.
int run_igtl_check(const IgtlCheckOptions& options, Io& io);

}  // namespace zstar::ctl
