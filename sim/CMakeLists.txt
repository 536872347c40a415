# zstar::sim: the pointer's motion and sensor model (a product feature: zstar-fake --simulate).
add_library(zstar_sim STATIC src/stroke_simulator.cpp)
add_library(zstar::sim ALIAS zstar_sim)
target_include_directories(zstar_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# No dependencies: plain double arithmetic and an in-house PRNG keep the stream bit-identical.
zstar_target_warnings(zstar_sim)
