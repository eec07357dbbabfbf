# libFuzzer targets; configure with CXX=clang++ -DSURFELWAVE_FUZZ=ON (see `make fuzz`).
add_executable(fuzz_ply_reader ply_reader_fuzz.cpp)
target_compile_options(fuzz_ply_reader PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_ply_reader PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_ply_reader PRIVATE surfelwave)
set_target_properties(fuzz_ply_reader PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)

# The zerotree decoder on arbitrary bytes (a fixed level-3 tree, 2 channels).
add_executable(fuzz_zerotree_decoder zerotree_decoder_fuzz.cpp)
target_compile_options(fuzz_zerotree_decoder PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_zerotree_decoder PRIVATE -fsanitize=fuzzer,address,undefined)
target_include_directories(fuzz_zerotree_decoder PRIVATE ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(fuzz_zerotree_decoder PRIVATE surfelwave)
set_target_properties(fuzz_zerotree_decoder PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)

# The whole .sfw decoder; most inputs are wrapped in a valid header to get past the checksums.
add_executable(fuzz_sfw_decoder sfw_decoder_fuzz.cpp)
target_compile_options(fuzz_sfw_decoder PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_sfw_decoder PRIVATE -fsanitize=fuzzer,address,undefined)
target_include_directories(fuzz_sfw_decoder PRIVATE ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(fuzz_sfw_decoder PRIVATE surfelwave)
set_target_properties(fuzz_sfw_decoder PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
