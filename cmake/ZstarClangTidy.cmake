# ZSTAR_CLANG_TIDY=ON runs clang-tidy (config in .clang-tidy) on every source, tests included,
# while it compiles; its findings are printed as warnings (the gate is `./run.sh tidy`, which
# checks the sources without the tests and fails on any finding). The compile commands are
# GCC's, so clang is told to ignore GCC-only warning options (-Wduplicated-cond, -Wlogical-op,
# ...), and -Wno-error keeps clang's versions of the compiler warnings from failing the build
# under ZSTAR_WERROR (-Werror): GCC's are the ones that count.
if(ZSTAR_CLANG_TIDY)
  find_program(ZSTAR_CLANG_TIDY_EXE NAMES clang-tidy-14 clang-tidy REQUIRED)
  set(CMAKE_CXX_CLANG_TIDY ${ZSTAR_CLANG_TIDY_EXE}
    --extra-arg=-Wno-unknown-warning-option --extra-arg=-Wno-error)
endif()
