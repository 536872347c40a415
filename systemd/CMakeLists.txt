# systemd and udev integration: the service and socket units, the udev rule, sysusers.d and
# tmpfiles.d snippets, an example configuration. Install directories follow pkg-config's systemd
# variables evaluated under CMAKE_INSTALL_PREFIX (so staged and /usr/local installs stay inside
# the prefix); override with -DZSTAR_SYSTEMD_UNITDIR=... etc.

# zstar_systemd_dir(<var> <pkg-config variable> <fallback relative to the prefix>)
function(zstar_systemd_dir var pcvar fallback)
  if(DEFINED ${var})
    return()
  endif()
  set(dir "${CMAKE_INSTALL_PREFIX}/${fallback}")
  if(PKG_CONFIG_EXECUTABLE)
    execute_process(
      COMMAND ${PKG_CONFIG_EXECUTABLE}
              --define-variable=prefix=${CMAKE_INSTALL_PREFIX}
              --define-variable=root_prefix=${CMAKE_INSTALL_PREFIX}
              --define-variable=rootprefix=${CMAKE_INSTALL_PREFIX}
              --variable=${pcvar} systemd
      OUTPUT_VARIABLE out OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc)
    if(rc EQUAL 0 AND out MATCHES "^/")
      set(dir "${out}")
    endif()
  endif()
  # Relative to the prefix when inside it, so `cmake --install --prefix` relocates it.
  string(FIND "${dir}/" "${CMAKE_INSTALL_PREFIX}/" at)
  if(at EQUAL 0)
    file(RELATIVE_PATH dir "${CMAKE_INSTALL_PREFIX}" "${dir}")
  endif()
  set(${var} "${dir}" CACHE PATH "install directory (${pcvar})")
endfunction()

zstar_systemd_dir(ZSTAR_SYSTEMD_UNITDIR systemdsystemunitdir lib/systemd/system)
zstar_systemd_dir(ZSTAR_SYSUSERSDIR sysusersdir lib/sysusers.d)
zstar_systemd_dir(ZSTAR_TMPFILESDIR tmpfilesdir lib/tmpfiles.d)
# udev.pc is not always installed (libudev-dev); its udevdir is ${prefix}/lib/udev on Debian.
set(ZSTAR_UDEVRULESDIR "lib/udev/rules.d" CACHE PATH "install directory for udev rules")
set(ZSTAR_DOCDIR "${CMAKE_INSTALL_DATAROOTDIR}/doc/zstard" CACHE PATH "zstard documentation")
if(IS_ABSOLUTE "${ZSTAR_DOCDIR}")
  set(ZSTARD_FULL_DOCDIR "${ZSTAR_DOCDIR}")
else()
  set(ZSTARD_FULL_DOCDIR "${CMAKE_INSTALL_PREFIX}/${ZSTAR_DOCDIR}")
endif()

configure_file(zstard.service.in ${CMAKE_CURRENT_BINARY_DIR}/zstard.service @ONLY)
configure_file(zstard.socket ${CMAKE_CURRENT_BINARY_DIR}/zstard.socket COPYONLY)

install(FILES ${CMAKE_CURRENT_BINARY_DIR}/zstard.service ${CMAKE_CURRENT_BINARY_DIR}/zstard.socket
        DESTINATION ${ZSTAR_SYSTEMD_UNITDIR} COMPONENT systemd)
install(FILES 70-zstar3.rules DESTINATION ${ZSTAR_UDEVRULESDIR} COMPONENT systemd)
install(FILES zstard.sysusers.conf DESTINATION ${ZSTAR_SYSUSERSDIR} RENAME zstard.conf
        COMPONENT systemd)
install(FILES zstard.tmpfiles.conf DESTINATION ${ZSTAR_TMPFILESDIR} RENAME zstard.conf
        COMPONENT systemd)
install(FILES zstard.conf.example README.md DESTINATION ${ZSTAR_DOCDIR} COMPONENT systemd)
# OpenIGTLink over TCP (loopback): examples only, never in the unit directory or in
# zstard.service.d/, so network access stays the operator's explicit choice (systemd/README.md).
# zstard-igtl.socket + zstard-igtl.conf: socket activation, the preferred way (the service keeps
# its network sandbox); zstard-igtl-network.conf: the direct-network alternative for [igtl] port=.
install(FILES zstard-igtl.socket zstard-igtl.conf zstard-igtl-network.conf
        DESTINATION ${ZSTAR_DOCDIR} COMPONENT systemd)
