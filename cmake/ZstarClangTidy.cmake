# ZSTAR_CLANG_TIDY=ON runs clang-tidy (config in .clang-tidy) on every project source.
if(ZSTAR_CLANG_TIDY)
  find_program(ZSTAR_CLANG_TIDY_EXE NAMES clang-tidy-14 clang-tidy REQUIRED)
  set(CMAKE_CXX_CLANG_TIDY ${ZSTAR_CLANG_TIDY_EXE})
endif()
