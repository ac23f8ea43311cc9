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

if(FRACDEM_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FRACDEM_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # The reader's own sources are compiled here with coverage and sanitizers; the rest of the
  # core (not reached by parsing) comes uninstrumented from the library.
  add_executable(fuzz_case_parser fuzz_case_parser.cpp ${PROJECT_SOURCE_DIR}/core/case_file.cpp
                                  ${PROJECT_SOURCE_DIR}/core/units.cpp)
  target_compile_options(fuzz_case_parser PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_case_parser PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_case_parser PRIVATE fracdem::core tomlplusplus::tomlplusplus)
endif()
