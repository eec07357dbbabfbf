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

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nanoflann REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
find_package(OpenMP REQUIRED)

add_compile_options(-Wall -Wextra -Wpedantic)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-restrict)  # GCC 12 false positives inside <string>
endif()
if(SURFELWAVE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(SURFELWAVE_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# The library: one file per stage, collected by folder.
file(GLOB_RECURSE SURFELWAVE_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.cpp)
add_library(surfelwave ${SURFELWAVE_SOURCES})
target_include_directories(surfelwave
  PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/include>
  PRIVATE ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(surfelwave PUBLIC Eigen3::Eigen PRIVATE nanoflann::nanoflann PNG::PNG OpenMP::OpenMP_CXX)

add_executable(surfelwave-cli tools/surfelwave.cpp)
set_target_properties(surfelwave-cli PROPERTIES OUTPUT_NAME surfelwave RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(surfelwave-cli PRIVATE surfelwave CLI11::CLI11 OpenMP::OpenMP_CXX)

set(SURFELWAVE_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Real test models (read, never copied)")

if(SURFELWAVE_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SURFELWAVE_BENCH)
  add_subdirectory(bench)
endif()
if(SURFELWAVE_FUZZ)
  add_subdirectory(fuzz)
endif()
