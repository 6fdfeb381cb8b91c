# fmi2_platform(OUT SYSTEM_NAME POINTER_SIZE): the FMI 2.0 folder of binaries/ for a platform,
# e.g. (Linux, 8) -> linux64, (Darwin, 8) -> darwin64, (Windows, 4) -> win32. SYSTEM_NAME is a
# CMAKE_SYSTEM_NAME, POINTER_SIZE a CMAKE_SIZEOF_VOID_P. FMI 2.0 names only these three systems;
# another one gets its own lower-case name and a warning (importers will not look there).
function(fmi2_platform OUT SYSTEM_NAME POINTER_SIZE)
  if(SYSTEM_NAME STREQUAL "Windows")
    set(SYSTEM win)
  elseif(SYSTEM_NAME STREQUAL "Darwin")
    set(SYSTEM darwin)
  elseif(SYSTEM_NAME STREQUAL "Linux")
    set(SYSTEM linux)
  else()
    string(TOLOWER "${SYSTEM_NAME}" SYSTEM)
    message(WARNING "${SYSTEM_NAME} is not an FMI 2.0 platform (win, linux, darwin): binaries go to ${SYSTEM}")
  endif()
  if(NOT POINTER_SIZE MATCHES "^(4|8)$")
    message(FATAL_ERROR "fmi2_platform: pointer size '${POINTER_SIZE}' is neither 4 nor 8")
  endif()
  math(EXPR BITS "${POINTER_SIZE} * 8")
  set(${OUT} ${SYSTEM}${BITS} PARENT_SCOPE)
endfunction()
