# libFuzzer targets; configure with CXX=clang++ -DSURFELWAVE_FUZZ=ON (see `make fuzz`).
add_executable(fuzz_ply_reader ply_reader_fuzz.cpp)
target_compile_options(fuzz_ply_reader PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_ply_reader PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_ply_reader PRIVATE surfelwave)
set_target_properties(fuzz_ply_reader PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
