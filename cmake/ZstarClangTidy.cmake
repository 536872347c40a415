# ZSTAR_CLANG_TIDY=ON runs clang-tidy (config in .clang-tidy) on every project source while it
# compiles. The compile commands are GCC's: clang-tidy (clang) is told to ignore the GCC-only
# warning options (-Wduplicated-cond, -Wlogical-op, ...) instead of failing on them.
if(ZSTAR_CLANG_TIDY)
  find_program(ZSTAR_CLANG_TIDY_EXE NAMES clang-tidy-14 clang-tidy REQUIRED)
  set(CMAKE_CXX_CLANG_TIDY ${ZSTAR_CLANG_TIDY_EXE} --extra-arg=-Wno-unknown-warning-option)
endif()
