# CLI tests of the fracture cell's loading path and default run (issue 11 items 2 and 6,
# tests/cli_load.sh): check lists the expanded levels; a bad level list is refused (exit 1,
# file, line, key) leaving no run folder; `fracdem run` defaults to profiles/embedment.toml; a
# run resumed past the first stage reports the levels of the uninterrupted run.
# Included from apps/CMakeLists.txt inside its BUILD_TESTING block (cli_runs set).
foreach(mode check bad default resume)
  add_test(NAME fracdem_cli.load_${mode}
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/cli_load.sh $<TARGET_FILE:fracdem>
                   ${PROJECT_SOURCE_DIR}/tests/data ${cli_runs}/load_${mode} ${mode})
  set_tests_properties(fracdem_cli.load_${mode} PROPERTIES TIMEOUT 300)
endforeach()
# A sieve range that does not exist: the refusal lists the proppant sizes and the meshes.
add_test(NAME fracdem_cli.load_sieve_lists_known_sizes
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;run;${PROJECT_SOURCE_DIR}/tests/data/loading_path.toml;--out;${cli_runs}/load_sieve;--set;generate.1.sieve=\"20/45/70\""
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=key 'sieve' = '20/45/70': expected a mesh range .*the proppant sizes 12/20, 16/30, 20/40, 30/50, 40/70, 40/80 .* or any pair of the meshes 8 10 12 .* 140 200"
                 -DABSENT_FILE=${cli_runs}/load_sieve -P ${cli_expect})
