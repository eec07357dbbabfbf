find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB_RECURSE TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(surfelwave-tests ${TEST_SOURCES})
target_include_directories(surfelwave-tests PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(surfelwave-tests PRIVATE surfelwave nanoflann::nanoflann GTest::gtest_main OpenMP::OpenMP_CXX)
target_compile_definitions(surfelwave-tests PRIVATE
  SURFELWAVE_SHARED_DATA="${SURFELWAVE_SHARED_DATA}"
  SURFELWAVE_CLI="$<TARGET_FILE:surfelwave-cli>"
  SURFELWAVE_TEST_TMP="${CMAKE_BINARY_DIR}/test-tmp"
  SURFELWAVE_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
add_dependencies(surfelwave-tests surfelwave-cli)
gtest_discover_tests(surfelwave-tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# A second, independent PLY reader (Open3D from Debian) reads what we write.
find_program(SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SYSTEM_PYTHON3)
  add_test(NAME open3d_reads_our_ply
    COMMAND ${SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/open3d_reads_our_ply.py $<TARGET_FILE:surfelwave-cli> ${CMAKE_BINARY_DIR}/test-tmp)
  set_tests_properties(open3d_reads_our_ply PROPERTIES TIMEOUT 120)
endif()
