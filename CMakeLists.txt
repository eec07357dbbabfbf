cmake_minimum_required(VERSION 3.22)
project(surfelwave VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SURFELWAVE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SURFELWAVE_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(SURFELWAVE_TESTS "Build tests" ON)
option(SURFELWAVE_BENCH "Build benchmarks" ON)
option(SURFELWAVE_PYTHON "Build the Python module (pybind11, numpy; Debian's /usr/bin/python3)" ON)
if(SURFELWAVE_PYTHON AND (SURFELWAVE_SANITIZE OR SURFELWAVE_FUZZ))
  message(STATUS "surfelwave: no Python module in a sanitizer or fuzz build (ASan and the interpreter do not mix)")
  set(SURFELWAVE_PYTHON OFF)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nanoflann REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
find_package(OpenMP REQUIRED)
if(SURFELWAVE_PYTHON)
  # Debian's interpreter, which has numpy (python3-numpy); a pyenv or venv python3 earlier on PATH has not.
  if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The interpreter the Python module is built for")
  endif()
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.6 CONFIG REQUIRED)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy" RESULT_VARIABLE SURFELWAVE_NUMPY_MISSING OUTPUT_QUIET ERROR_QUIET)
  if(SURFELWAVE_NUMPY_MISSING)
    message(FATAL_ERROR "${Python3_EXECUTABLE} cannot import numpy: install python3-numpy (scripts/install-deps.sh), "
                        "pass -DPython3_EXECUTABLE=/path/to/python3, or configure with -DSURFELWAVE_PYTHON=OFF")
  endif()
  message(STATUS "surfelwave: Python module for ${Python3_EXECUTABLE} (${Python3_VERSION})")
endif()

add_compile_options(-Wall -Wextra -Wpedantic)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-restrict)  # GCC 12 false positives inside <string>
endif()
if(SURFELWAVE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SURFELWAVE_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fsanitize-coverage-ignorelist=${CMAKE_SOURCE_DIR}/fuzz/coverage_ignorelist.txt)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
option(BUILD_SHARED_LIBS "Build libsurfelwave as a shared library" OFF)

# The library: one file per stage, collected by folder.
file(GLOB_RECURSE SURFELWAVE_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.cpp)
add_library(surfelwave ${SURFELWAVE_SOURCES})
add_library(surfelwave::surfelwave ALIAS surfelwave)
set_target_properties(surfelwave PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
target_compile_features(surfelwave PUBLIC cxx_std_20)
target_include_directories(surfelwave
  PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_SOURCE_DIR}/src)
# nanoflann is header-only and used only inside src/: an installed static library has nothing of it to link.
target_link_libraries(surfelwave
  PUBLIC Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:nanoflann::nanoflann> PNG::PNG OpenMP::OpenMP_CXX)
# The stress pair loop of the fold-free map vectorises only when sqrt need not set errno and masked
# arithmetic may be done speculatively (no traps); both leave every value unchanged.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/mapping/fold_free.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math;-ffp-contract=off;-Wno-psabi")
# The refined geodesic update tests whether two circles meet by the square root of their
# discriminant: without errno a negative one gives NaN in one instruction, and NaN fails the test.
set_source_files_properties(${CMAKE_SOURCE_DIR}/src/graph/refined_geodesic.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno")

add_executable(surfelwave-cli tools/surfelwave.cpp)
set_target_properties(surfelwave-cli PROPERTIES OUTPUT_NAME surfelwave RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
if(BUILD_SHARED_LIBS)
  file(RELATIVE_PATH SURFELWAVE_BIN_TO_LIB /${CMAKE_INSTALL_BINDIR} /${CMAKE_INSTALL_LIBDIR})
  set_target_properties(surfelwave-cli PROPERTIES INSTALL_RPATH "$ORIGIN/${SURFELWAVE_BIN_TO_LIB}")
endif()
target_link_libraries(surfelwave-cli PRIVATE surfelwave CLI11::CLI11 OpenMP::OpenMP_CXX)

# Installed: the library, its headers, the CLI, a CMake package (find_package(surfelwave) gives
# surfelwave::surfelwave) and a pkg-config file. Both package files are relocatable.
set(SURFELWAVE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/surfelwave)
install(TARGETS surfelwave EXPORT surfelwaveTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${CMAKE_SOURCE_DIR}/include/surfelwave DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(TARGETS surfelwave-cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(EXPORT surfelwaveTargets NAMESPACE surfelwave:: DESTINATION ${SURFELWAVE_CMAKE_DIR})
configure_package_config_file(cmake/surfelwaveConfig.cmake.in ${CMAKE_BINARY_DIR}/surfelwaveConfig.cmake
  INSTALL_DESTINATION ${SURFELWAVE_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/surfelwaveConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/surfelwaveConfig.cmake ${CMAKE_BINARY_DIR}/surfelwaveConfigVersion.cmake
  DESTINATION ${SURFELWAVE_CMAKE_DIR})

# A static libsurfelwave needs its private libraries on the consumer's plain `--libs` link line;
# a shared one carries them itself.
file(RELATIVE_PATH SURFELWAVE_PC_TO_PREFIX /${CMAKE_INSTALL_LIBDIR}/pkgconfig /)
string(REGEX REPLACE "/$" "" SURFELWAVE_PC_TO_PREFIX "${SURFELWAVE_PC_TO_PREFIX}")
if(BUILD_SHARED_LIBS)
  set(SURFELWAVE_PC_REQUIRES "eigen3")
  set(SURFELWAVE_PC_REQUIRES_PRIVATE "libpng")
  set(SURFELWAVE_PC_LIBS "-L\${libdir} -lsurfelwave")
  set(SURFELWAVE_PC_LIBS_PRIVATE "${OpenMP_CXX_FLAGS}")
else()
  set(SURFELWAVE_PC_REQUIRES "eigen3 libpng")
  set(SURFELWAVE_PC_REQUIRES_PRIVATE "")
  set(SURFELWAVE_PC_LIBS "-L\${libdir} -lsurfelwave ${OpenMP_CXX_FLAGS}")
  set(SURFELWAVE_PC_LIBS_PRIVATE "")
endif()
configure_file(cmake/surfelwave.pc.in ${CMAKE_BINARY_DIR}/surfelwave.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/surfelwave.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

set(SURFELWAVE_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Real test models (read, never copied)")

if(SURFELWAVE_PYTHON)
  add_subdirectory(python)
endif()
if(SURFELWAVE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SURFELWAVE_BENCH)
  add_subdirectory(bench)
endif()
if(SURFELWAVE_FUZZ)
  set_property(SOURCE ${SURFELWAVE_SOURCES} APPEND PROPERTY OBJECT_DEPENDS ${CMAKE_SOURCE_DIR}/fuzz/coverage_ignorelist.txt)
  add_subdirectory(fuzz)
endif()
