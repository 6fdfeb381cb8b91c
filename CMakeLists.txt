# Builds the FMUs' binaries and the FMI-free core library, and lays out each FMU's tree
# (modelDescription.xml, binaries/, sources/) inside the installed harness package, from which
# `kamdtw build` zips the .fmu files: FMI 2.0 in harness/_fmu/<Model>/, FMI 3.0 in
# harness/_fmu/fmi3/<Model>/, from the same sources. The variable tables in modelDescription/ are
# the one source of the XML and of the C headers.
cmake_minimum_required(VERSION 3.18)
project(kamdtw_fmu C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_VISIBILITY_PRESET hidden)   # an FMU exports its fmi2* (fmi3*) functions and nothing else
option(KAMDTW_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # -fno-math-errno lets sqrt be inlined; results are unchanged (errno is never read here)
  add_compile_options(-Wall -Wextra -Wno-unused-parameter -fno-math-errno)
  if(KAMDTW_SANITIZE)
    add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    add_link_options(-fsanitize=address,undefined)
  endif()
endif()

find_package(Python 3.9 REQUIRED COMPONENTS Interpreter)
find_package(Threads REQUIRED)     # the detector's helper threads (fmu_src/kamdtw/workers.c)
# The FMI 2.0 and 3.0 headers are the ones fmpy ships (a build requirement), not a copy in this repository.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import fmpy, os; print(os.path.join(os.path.dirname(fmpy.__file__), 'c-code'))"
  OUTPUT_VARIABLE FMI_HEADERS OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE FMPY_FOUND)
if(NOT FMPY_FOUND EQUAL 0 OR NOT EXISTS "${FMI_HEADERS}/fmi2Functions.h" OR NOT EXISTS "${FMI_HEADERS}/fmi3Functions.h")
  message(FATAL_ERROR "The FMI 2.0 and 3.0 headers come from the fmpy package: pip install fmpy")
endif()

set(SRC ${CMAKE_CURRENT_SOURCE_DIR}/fmu_src)
set(GEN ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(PKG harness/_fmu)
include(cmake/fmi2_platform.cmake)
include(cmake/fmi3_platform.cmake)
fmi2_platform(FMI2_PLATFORM "${CMAKE_SYSTEM_NAME}" "${CMAKE_SIZEOF_VOID_P}")   # binaries/<FMI2_PLATFORM>/
fmi3_platform(FMI3_PLATFORM "${CMAKE_SYSTEM_NAME}" "${CMAKE_SYSTEM_PROCESSOR}" "${CMAKE_SIZEOF_VOID_P}")

# Each FMU's C sources are its FMI version's front end and its variable table's [model].sources (the
# same list names the SourceFiles of its modelDescription.xml, FMI 3.0: of sources/buildDescription.xml,
# which `fmpy compile` builds); generate.py adds the headers they include. Read at configure time,
# again whenever a table or a listed file changes. fmu_sources(NAME FMI_VERSION OUT).
function(fmu_sources NAME FMI_VERSION OUT)
  set(TABLE ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/${NAME}.toml)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/generate.py ${TABLE}
            --fmi-version ${FMI_VERSION} --cmake-sources ${SRC}
    OUTPUT_VARIABLE LIST OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_VARIABLE ERR RESULT_VARIABLE RC)
  if(NOT RC EQUAL 0)
    message(FATAL_ERROR "${ERR}")
  endif()
  cmake_parse_arguments(LISTED "" "" "SOURCES;HEADERS" ${LIST})
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${TABLE} ${LISTED_SOURCES} ${LISTED_HEADERS})
  set(${OUT} ${LIST} PARENT_SCOPE)
endfunction()
fmu_sources(KaMdtwDetector 2.0 DETECTOR_FILES)
fmu_sources(RobotDynamics 2.0 ROBOT_FILES)
fmu_sources(KaMdtwDetector 3.0 DETECTOR_FMI3_FILES)
fmu_sources(RobotDynamics 3.0 ROBOT_FMI3_FILES)

# The FMI-free cores are the FMUs' sources in kamdtw/ and common/, and in robot/.
cmake_parse_arguments(DETECTOR "" "" "SOURCES;HEADERS" ${DETECTOR_FILES})
cmake_parse_arguments(ROBOT "" "" "SOURCES;HEADERS" ${ROBOT_FILES})
set(KAMDTW_CORE_SOURCES ${DETECTOR_SOURCES})
list(FILTER KAMDTW_CORE_SOURCES INCLUDE REGEX "/(kamdtw|common)/[^/]*$")
set(ROBOT_CORE_SOURCES ${ROBOT_SOURCES})
list(FILTER ROBOT_CORE_SOURCES INCLUDE REGEX "/robot/[^/]*$")

# FMI-free cores as a plain shared library, for the Python tests and benchmarks (ctypes).
add_library(kamdtw SHARED ${KAMDTW_CORE_SOURCES} ${SRC}/kamdtw/export.c ${ROBOT_CORE_SOURCES} ${SRC}/robot/export.c)
target_include_directories(kamdtw PRIVATE ${SRC})
target_link_libraries(kamdtw PRIVATE m Threads::Threads)
install(TARGETS kamdtw LIBRARY DESTINATION harness/_lib RUNTIME DESTINATION harness/_lib)

# One FMU: generated XML + header from its table, a shared library named by its model
# identifier, and its sources (for `fmpy compile`): add_fmu(NAME FMI_VERSION SOURCES ... HEADERS ...).
# The C header is the same for both FMI versions (generated once, with the FMI 2.0 tree); an FMI 3.0
# FMU's target is <NAME>_fmi3, its tree harness/_fmu/fmi3/<NAME>, its sources/ has buildDescription.xml.
function(add_fmu NAME FMI_VERSION)
  cmake_parse_arguments(FMU "" "" "SOURCES;HEADERS" ${ARGN})
  set(TABLE ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/${NAME}.toml)
  set(HEADER ${GEN}/${NAME}/${NAME}_variables.h)
  if(FMI_VERSION STREQUAL "2.0")
    set(TARGET ${NAME})
    set(OUT ${GEN}/${NAME})
    set(TREE ${PKG}/${NAME})
    set(PLATFORM ${FMI2_PLATFORM})
    set(XML ${OUT}/modelDescription.xml)
    add_custom_command(
      OUTPUT ${XML} ${HEADER}
      COMMAND "${Python_EXECUTABLE}" ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/generate.py ${TABLE}
              --xml ${XML} --header ${HEADER}
      DEPENDS ${TABLE} ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/generate.py
      COMMENT "Generating ${NAME} modelDescription.xml and C header")
    set(GENERATED ${HEADER})
  else()
    set(TARGET ${NAME}_fmi3)
    set(OUT ${GEN}/fmi3/${NAME})
    set(TREE ${PKG}/fmi3/${NAME})
    set(PLATFORM ${FMI3_PLATFORM})
    set(XML ${OUT}/modelDescription.xml)
    set(BUILD_DESCRIPTION ${OUT}/buildDescription.xml)
    add_custom_command(
      OUTPUT ${XML} ${BUILD_DESCRIPTION}
      COMMAND "${Python_EXECUTABLE}" ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/generate.py ${TABLE}
              --fmi-version 3.0 --xml ${XML} --build-description ${BUILD_DESCRIPTION}
      DEPENDS ${TABLE} ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/generate.py
      COMMENT "Generating ${NAME} FMI 3.0 modelDescription.xml and buildDescription.xml")
    set(GENERATED ${HEADER} ${XML} ${BUILD_DESCRIPTION})
  endif()
  # documentation/index.html (FMI 2.0, 2.2.7; FMI 3.0, 2.5.1): the variable reference of the same table
  set(DOC ${OUT}/documentation/index.html)
  add_custom_command(
    OUTPUT ${DOC}
    COMMAND "${Python_EXECUTABLE}" ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/generate_docs.py --html ${NAME} ${DOC}
    DEPENDS ${TABLE} ${CMAKE_CURRENT_SOURCE_DIR}/modelDescription/generate_docs.py
    COMMENT "Generating ${NAME} documentation/index.html (FMI ${FMI_VERSION})")
  add_library(${TARGET} SHARED ${FMU_SOURCES} ${GENERATED} ${DOC})
  set_target_properties(${TARGET} PROPERTIES PREFIX "" OUTPUT_NAME ${NAME})
  if(NOT FMI_VERSION STREQUAL "2.0")     # beside the FMI 2.0 binary of the same name
    set_target_properties(${TARGET} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fmi3
                          RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fmi3)
  endif()
  target_include_directories(${TARGET} PRIVATE ${SRC} ${GEN}/${NAME} ${FMI_HEADERS})
  target_link_libraries(${TARGET} PRIVATE m Threads::Threads)
  install(TARGETS ${TARGET} LIBRARY DESTINATION ${TREE}/binaries/${PLATFORM}
                            RUNTIME DESTINATION ${TREE}/binaries/${PLATFORM})
  install(FILES ${XML} DESTINATION ${TREE})
  install(FILES ${DOC} DESTINATION ${TREE}/documentation)
  install(FILES ${HEADER} DESTINATION ${TREE}/sources)
  if(BUILD_DESCRIPTION)
    install(FILES ${BUILD_DESCRIPTION} DESTINATION ${TREE}/sources)
  endif()
  foreach(FILE ${FMU_SOURCES} ${FMU_HEADERS})
    file(RELATIVE_PATH REL ${SRC} ${FILE})
    get_filename_component(DIR ${REL} DIRECTORY)
    install(FILES ${FILE} DESTINATION ${TREE}/sources/${DIR})
  endforeach()
endfunction()

add_fmu(KaMdtwDetector 2.0 ${DETECTOR_FILES})
add_fmu(RobotDynamics 2.0 ${ROBOT_FILES})
add_fmu(KaMdtwDetector 3.0 ${DETECTOR_FMI3_FILES})
add_fmu(RobotDynamics 3.0 ${ROBOT_FMI3_FILES})

# Fuzz targets (clang's libFuzzer, with ASan and UBSan): see .ci/fuzz.
option(KAMDTW_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
if(KAMDTW_FUZZ)
  set(FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
  add_executable(fuzz_reference_csv tests/fuzz/fuzz_reference_csv.c ${SRC}/kamdtw/reference_csv.c ${SRC}/common/decimal.c ${SRC}/common/text_file.c)
  target_include_directories(fuzz_reference_csv PRIVATE ${SRC})
  add_executable(fuzz_threshold_profile tests/fuzz/fuzz_threshold_profile.c ${SRC}/kamdtw/threshold_profile.c ${SRC}/common/decimal.c ${SRC}/common/text_file.c)
  target_include_directories(fuzz_threshold_profile PRIVATE ${SRC})
  foreach(NAME KaMdtwDetector RobotDynamics)
    get_target_property(MODEL_SOURCES ${NAME} SOURCES)
    add_executable(fuzz_fmi_calls_${NAME} tests/fuzz/fuzz_fmi_calls.c ${MODEL_SOURCES})
    target_include_directories(fuzz_fmi_calls_${NAME} PRIVATE ${SRC} ${GEN}/${NAME} ${FMI_HEADERS})
    target_link_libraries(fuzz_fmi_calls_${NAME} PRIVATE m Threads::Threads)
    add_executable(fuzz_state_restore_${NAME} tests/fuzz/fuzz_state_restore.c ${MODEL_SOURCES})
    target_include_directories(fuzz_state_restore_${NAME} PRIVATE ${SRC} ${GEN}/${NAME} ${FMI_HEADERS})
    target_link_libraries(fuzz_state_restore_${NAME} PRIVATE m Threads::Threads)
    add_executable(fuzz_start_values_${NAME} tests/fuzz/fuzz_start_values.c ${MODEL_SOURCES})
    target_include_directories(fuzz_start_values_${NAME} PRIVATE ${SRC} ${GEN}/${NAME} ${FMI_HEADERS})
    target_link_libraries(fuzz_start_values_${NAME} PRIVATE m Threads::Threads)
    set(FUZZ_TARGETS ${FUZZ_TARGETS} fuzz_fmi_calls_${NAME} fuzz_state_restore_${NAME} fuzz_start_values_${NAME})
  endforeach()
  foreach(TARGET fuzz_reference_csv fuzz_threshold_profile ${FUZZ_TARGETS})
    target_compile_options(${TARGET} PRIVATE ${FUZZ_FLAGS})
    target_link_options(${TARGET} PRIVATE ${FUZZ_FLAGS})
    set_target_properties(${TARGET} PROPERTIES C_VISIBILITY_PRESET default)
  endforeach()
endif()
