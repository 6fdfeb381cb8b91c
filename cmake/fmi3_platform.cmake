# fmi3_platform(OUT SYSTEM_NAME PROCESSOR POINTER_SIZE): the FMI 3.0 folder of binaries/ for a
# platform, <architecture>-<system>, e.g. (Linux, x86_64, 8) -> x86_64-linux, (Darwin, arm64, 8) ->
# aarch64-darwin, (Windows, AMD64, 8) -> x86_64-windows. SYSTEM_NAME is a CMAKE_SYSTEM_NAME,
# PROCESSOR a CMAKE_SYSTEM_PROCESSOR, POINTER_SIZE a CMAKE_SIZEOF_VOID_P (it tells a 32-bit build on
# a 64-bit processor). Another system or processor gets its own lower-case name and a warning.
function(fmi3_platform OUT SYSTEM_NAME PROCESSOR POINTER_SIZE)
  string(TOLOWER "${SYSTEM_NAME}" SYSTEM)
  if(NOT SYSTEM MATCHES "^(linux|windows|darwin)$")
    message(WARNING "${SYSTEM_NAME} is not an FMI 3.0 platform (linux, windows, darwin): binaries go to ${SYSTEM}")
  endif()
  string(TOLOWER "${PROCESSOR}" CPU)
  if(CPU MATCHES "^(x86_64|amd64|x64|i[3-6]86|x86)$")
    set(ARCH x86_64)
    if(POINTER_SIZE EQUAL 4)
      set(ARCH x86)
    endif()
  elseif(CPU MATCHES "^(aarch64|arm64)$")
    set(ARCH aarch64)
    if(POINTER_SIZE EQUAL 4)
      set(ARCH aarch32)
    endif()
  else()
    set(ARCH ${CPU})
    message(WARNING "${PROCESSOR} is not an FMI 3.0 architecture (x86_64, x86, aarch64, aarch32): binaries go to ${ARCH}-${SYSTEM}")
  endif()
  set(${OUT} ${ARCH}-${SYSTEM} PARENT_SCOPE)
endfunction()
