# The case-parser fuzz target. With clang and -DFRACDEM_FUZZ=ON it is a libFuzzer binary
# (`fuzz_case_parser CORPUS_DIR -max_total_time=60`); every build also runs it through the
# deterministic smoke driver on the profiles and test cases.
option(FRACDEM_FUZZ "build the libFuzzer case-parser target (clang only)" OFF)

set(fuzz_seeds
  ${PROJECT_SOURCE_DIR}/profiles/default.toml
  ${PROJECT_SOURCE_DIR}/profiles/impact.toml
  ${PROJECT_SOURCE_DIR}/profiles/packing.toml
  ${PROJECT_SOURCE_DIR}/profiles/bonded_block.toml
  ${PROJECT_SOURCE_DIR}/tests/data/bad_unit.toml
)

add_executable(fuzz_case_parser_smoke fuzz_case_parser.cpp smoke_main.cpp)
target_link_libraries(fuzz_case_parser_smoke PRIVATE fracdem::core fracdem_warnings)
add_test(NAME fuzz_case_parser_smoke COMMAND fuzz_case_parser_smoke 3000 ${fuzz_seeds})

# The checkpoint-reader fuzz target (fuzz_checkpoint.cpp); its smoke run edits the checkpoint in
# every way on a spread of targets and then 150 random ways.
add_executable(fuzz_checkpoint_smoke fuzz_checkpoint.cpp checkpoint_smoke_main.cpp)
target_link_libraries(fuzz_checkpoint_smoke PRIVATE fracdem::core fracdem_warnings)
add_test(NAME fuzz_checkpoint_smoke COMMAND fuzz_checkpoint_smoke 150)

if(FRACDEM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FRACDEM_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # The reader's own sources are compiled here with coverage and sanitizers; the rest of the
  # core (not reached by parsing) comes uninstrumented from the library.
  add_executable(fuzz_case_parser fuzz_case_parser.cpp ${PROJECT_SOURCE_DIR}/core/io/case_file.cpp
                                  ${PROJECT_SOURCE_DIR}/core/io/units.cpp)
  target_compile_options(fuzz_case_parser PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_case_parser PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_case_parser PRIVATE fracdem::core tomlplusplus::tomlplusplus)

  # The checkpoint reader hands an accepted state to the whole step loop, so in a fuzz build
  # the entire core and the kernels are instrumented (coverage for the fuzzer, ASan and UBSan
  # aborting at the first report): a state the validators let through that makes any kernel
  # misbehave is found. `fuzz_checkpoint CORPUS_DIR -max_total_time=600`.
  foreach(lib fracdem_core fracdem_kernels)
    target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link,address,undefined
                                          -fno-sanitize-recover=all)
  endforeach()
  add_executable(fuzz_checkpoint fuzz_checkpoint.cpp)
  target_compile_options(fuzz_checkpoint PRIVATE -fsanitize=fuzzer,address,undefined
                                                 -fno-sanitize-recover=all)
  target_link_options(fuzz_checkpoint PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_checkpoint PRIVATE fracdem::core)
endif()
