// The one way the project includes Boost.Asio (GCC 12 + C++20 needs <utility> first, asio#944).
#pragma once

#include <utility>  // must precede Boost.Asio

#include <boost/asio.hpp>
