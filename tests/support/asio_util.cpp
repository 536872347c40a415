// run_until: an Asio loop driven until a condition holds.
#include "asio_util.hpp"

namespace zstar::test {

bool run_until(boost::asio::io_context& io,
               const std::function<bool()>& predicate,
               std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!predicate()) {
        if (std::chrono::steady_clock::now() >= deadline) {
            return predicate();
        }
        io.restart();
        io.run_for(std::chrono::milliseconds(5));
    }
    return true;
}

}  // namespace zstar::test
