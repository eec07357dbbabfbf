find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB_RECURSE TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(surfelwave-tests ${TEST_SOURCES})
target_include_directories(surfelwave-tests PRIVATE ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR}/tools ${CMAKE_CURRENT_SOURCE_DIR})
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

# `cmake --install` into a scratch prefix, then a find_package consumer and a pkg-config consumer
# are built and run against the installed copy alone.
find_program(PKG_CONFIG_EXECUTABLE NAMES pkg-config)
if(PKG_CONFIG_EXECUTABLE)
  set(SURFELWAVE_CONSUMER_FLAGS "")
  if(SURFELWAVE_SANITIZE)
    set(SURFELWAVE_CONSUMER_FLAGS "-fsanitize=address,undefined")  # the installed library needs the runtimes
  endif()
  add_test(NAME install_consumer
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/run_consumer.sh ${CMAKE_BINARY_DIR} ${CMAKE_CXX_COMPILER}
            "${SURFELWAVE_CONSUMER_FLAGS}")
  set_tests_properties(install_consumer PROPERTIES TIMEOUT 300)
else()
  message(WARNING "pkg-config not found: the install_consumer test is not run (scripts/install-deps.sh installs it)")
endif()
