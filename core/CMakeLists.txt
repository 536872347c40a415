# zstar::core: the stroke pipeline. Pure and deterministic: no I/O, no threads, no logging.
add_library(zstar_core STATIC
  src/attitude.cpp
  src/calibration.cpp
  src/key_value_text.cpp
  src/default_method.cpp
  src/fir_filter.cpp
  src/integrator.cpp
  src/pipeline.cpp
  src/rest_detector.cpp
  src/self_calibrator.cpp
  src/solver_scratch.cpp
  src/thesis_method.cpp
  src/uncertainty.cpp
)
add_library(zstar::core ALIAS zstar_core)
target_include_directories(zstar_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(zstar_core PUBLIC zstar::common Eigen3::Eigen)
zstar_target_warnings(zstar_core)
