// Test helper for suites that run an Asio loop (driver, daemon, integration): zstar_test_support.
#pragma once

#include <chrono>
#include <functional>

#include "zstar/driver/asio.hpp"

namespace zstar::test {

/// Runs `io` until `predicate` holds or `timeout` passes; returns the predicate's last value.
/// Never sleeps a fixed time: it only waits for handlers.
bool run_until(boost::asio::io_context& io,
               const std::function<bool()>& predicate,
               std::chrono::milliseconds timeout);

}  // namespace zstar::test
