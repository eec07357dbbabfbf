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

# The README's C++ example (README.md "Use it from C++" shows this file; tests/python/test_readme.py
# checks that they agree), built against the library and run on a generated model.
add_executable(compress_example ${CMAKE_SOURCE_DIR}/examples/cpp/compress_example.cpp)
target_link_libraries(compress_example PRIVATE surfelwave)
add_test(NAME example_cpp_compress COMMAND compress_example)
set_tests_properties(example_cpp_compress PROPERTIES TIMEOUT 120 PASS_REGULAR_EXPRESSION "E_RMS .* D2 PSNR")

# The README's code blocks are the example files, character for character (needs no module).
if(SYSTEM_PYTHON3)
  add_test(NAME readme_examples_match
    COMMAND ${SYSTEM_PYTHON3} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python/test_readme.py)
  set_tests_properties(readme_examples_match PROPERTIES TIMEOUT 60 ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
endif()

# The Python module against the CLI: same streams, same decoded surfels, same reports; the examples.
if(SURFELWAVE_PYTHON)
  add_test(NAME python_pytest
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider --basetemp=${CMAKE_BINARY_DIR}/pytest-tmp
            --ignore=${CMAKE_CURRENT_SOURCE_DIR}/python/test_readme.py ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_pytest PROPERTIES TIMEOUT 300 ENVIRONMENT
    "PYTHONPATH=$<TARGET_FILE_DIR:surfelwave_python>;PYTHONDONTWRITEBYTECODE=1;SURFELWAVE_CLI=$<TARGET_FILE:surfelwave-cli>;SURFELWAVE_CPP_EXAMPLE=$<TARGET_FILE:compress_example>")
endif()
