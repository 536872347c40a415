# zstar_target_warnings(<target>): the project's warning set, per target (spdlog style).
function(zstar_target_warnings target)
  set(warnings
    -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wnon-virtual-dtor
    -Woverloaded-virtual -Wold-style-cast -Wcast-qual -Wdouble-promotion
    -Wformat=2 -Werror=format-security -Wimplicit-fallthrough -Wmissing-declarations)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # -Wnull-dereference stays off for GCC: at -O2 it fires inside inlined Boost.Asio code.
    list(APPEND warnings -Wduplicated-cond -Wduplicated-branches -Wlogical-op)
  else()
    list(APPEND warnings -Wnull-dereference)
  endif()
  if(ZSTAR_WERROR)
    list(APPEND warnings -Werror)
  endif()
  target_compile_options(${target} PRIVATE ${warnings})
  target_compile_definitions(${target} PRIVATE $<$<CONFIG:Debug>:_GLIBCXX_ASSERTIONS>)
endfunction()
