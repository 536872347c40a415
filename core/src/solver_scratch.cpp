// Scratch buffers shared by the stroke solvers.
#include "zstar/core/stroke_solver.hpp"

namespace zstar::core {

void SolverScratch::reserve(std::size_t n) {
    a.reserve(n);
    b.reserve(n);
    c.reserve(n);
    d.reserve(n);
    e.reserve(n);
    f.reserve(n);
}

void SolverScratch::prepare(std::size_t n, const FirConfig& fir_config) {
    reserve(n);
    fir.emplace(fir_config);
}

}  // namespace zstar::core
