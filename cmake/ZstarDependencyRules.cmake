# zstar_check_dependency_rules(): fails the configure step when the libraries' dependency
# direction is broken (docs/architecture.md). driver, core and proto are independent of each
# other and of everything else in the tree: they may link zstar::common (constants) and
# third-party libraries only. igtl and sim may link nothing of the project either.
function(zstar_check_dependency_rules)
  set(independent zstar_driver zstar_core zstar_proto zstar_igtl zstar_sim)
  foreach(target IN LISTS independent)
    foreach(property LINK_LIBRARIES INTERFACE_LINK_LIBRARIES)
      get_target_property(deps ${target} ${property})
      if(NOT deps)
        continue()
      endif()
      foreach(dep IN LISTS deps)
        # Generator expressions such as $<LINK_ONLY:...> wrap a name: look at the name.
        string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" name "${dep}")
        if(name MATCHES "^zstar(::|_)" AND NOT name MATCHES "^zstar(::|_)common$")
          message(FATAL_ERROR
            "${target} links ${name}: driver, core, proto, igtl and sim must not depend on "
            "another zstar library (only zstar::common); adapt between them in daemon/ "
            "(docs/architecture.md)")
        endif()
      endforeach()
    endforeach()
  endforeach()
endfunction()
