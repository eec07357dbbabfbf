# libFuzzer targets; configure with CXX=clang++ -DSURFELWAVE_FUZZ=ON (see `make fuzz`).
function(surfelwave_fuzzer name source)
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/src)
  target_link_libraries(${name} PRIVATE surfelwave)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

surfelwave_fuzzer(fuzz_ply_reader ply_reader_fuzz.cpp)
# The zerotree decoder on arbitrary bytes (a fixed level-3 tree, 2 channels).
surfelwave_fuzzer(fuzz_zerotree_decoder zerotree_decoder_fuzz.cpp)
# The whole .sfw decoder; most inputs are wrapped in a valid header to get past the checksums.
surfelwave_fuzzer(fuzz_sfw_decoder sfw_decoder_fuzz.cpp)
