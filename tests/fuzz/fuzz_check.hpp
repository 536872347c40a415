// The fuzz targets' oracle: an invariant that fails aborts with a message libFuzzer shows next to
// the input that broke it.
#pragma once

#include <cstdio>
#include <cstdlib>

namespace zstar::fuzz {

inline void check(bool ok, const char* what) {
    if (!ok) {
        std::fputs("fuzz invariant violated: ", stderr);
        std::fputs(what, stderr);
        std::fputs("\n", stderr);
        std::abort();
    }
}

}  // namespace zstar::fuzz
