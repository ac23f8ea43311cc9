add_executable(fracdem fracdem.cpp)
target_link_libraries(fracdem PRIVATE fracdem::core CLI11::CLI11 TBB::tbb fracdem_warnings)
# The revision goes into every result's /meta; it is read at configure time.
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                OUTPUT_VARIABLE fracdem_git_revision OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT fracdem_git_revision)
  set(fracdem_git_revision unknown)
endif()
target_compile_definitions(fracdem PRIVATE FRACDEM_GIT_REVISION="${fracdem_git_revision}"
                                           FRACDEM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(BUILD_TESTING)
  set(cli_expect ${PROJECT_SOURCE_DIR}/tests/cli_expect.cmake)
  set(bad_case ${PROJECT_SOURCE_DIR}/tests/data/bad_unit.toml)
  set(cli_runs ${CMAKE_CURRENT_BINARY_DIR}/cli_runs)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_ckpt.cmake)
  # Bad input: status 1, the message names file:line and the key, on stderr.
  # Resume bitwise: from a checkpoint in the compression stage and one in the hold stage.
  add_test(NAME fracdem_cli.resume_is_bitwise
           COMMAND ${CMAKE_COMMAND} -DFRACDEM=$<TARGET_FILE:fracdem>
                   -DCASE=${PROJECT_SOURCE_DIR}/profiles/default.toml -DDIR=${cli_runs}/resume
                   -DINTERVAL=3000 "-DCHECKPOINTS=checkpoint_0000003000.h5;checkpoint_0000009000.h5"
                   -P ${PROJECT_SOURCE_DIR}/tests/cli_resume.cmake)
  # The same in precision "float": contact history and bond state stored in float, the
  # checkpoint's columns in double (DESIGN §6).
  add_test(NAME fracdem_cli.resume_is_bitwise_float
           COMMAND ${CMAKE_COMMAND} -DFRACDEM=$<TARGET_FILE:fracdem>
                   -DCASE=${PROJECT_SOURCE_DIR}/profiles/default.toml -DDIR=${cli_runs}/resume_float
                   -DINTERVAL=3000 "-DCHECKPOINTS=checkpoint_0000003000.h5;checkpoint_0000009000.h5"
                   "-DSETS=simulation.precision='float'"
                   -P ${PROJECT_SOURCE_DIR}/tests/cli_resume.cmake)
  # The same with a Morton reorder only at every 3rd neighbour rebuild, and only at the first
  # (simulation.reorder_interval 3 and 0): the checkpoint's build count must bring the resumed
  # run to the same reorders. The packing profile's grains fall (here at 100 g for 3 ms, then
  # settle for 1 ms; ~9 200 steps) across many neighbour cells, so that the order changes.
  foreach(n 3 0)
    add_test(NAME fracdem_cli.resume_is_bitwise_reorder_interval_${n}
             COMMAND ${CMAKE_COMMAND} -DFRACDEM=$<TARGET_FILE:fracdem>
                     -DCASE=${PROJECT_SOURCE_DIR}/profiles/packing.toml -DDIR=${cli_runs}/resume_reorder_${n}
                     -DINTERVAL=3000 "-DCHECKPOINTS=checkpoint_0000003000.h5;checkpoint_0000009000.h5"
                     "-DSETS=simulation.reorder_interval=${n};simulation.gravity=[0,0,'-1000 m/s^2'];stage.0.time='3 ms';stage.1.time='1 ms'"
                     -P ${PROJECT_SOURCE_DIR}/tests/cli_resume.cmake)
  endforeach()
  add_test(NAME fracdem_cli.check_bad_case
           COMMAND ${CMAKE_COMMAND} "-DCMD=$<TARGET_FILE:fracdem>;check;${bad_case}" -DEXPECT_RC=1
                   "-DSTDERR_REGEX=bad_unit\\.toml:6:[0-9]+: .*key 'density'.*expected a density"
                   -P ${cli_expect})
  add_test(NAME fracdem_cli.run_bad_case
           COMMAND ${CMAKE_COMMAND}
                   "-DCMD=$<TARGET_FILE:fracdem>;run;${bad_case};--out;${cli_runs}/bad" -DEXPECT_RC=1
                   "-DSTDERR_REGEX=bad_unit\\.toml:6:" -DABSENT_FILE=${cli_runs}/bad/summary.json
                   -P ${cli_expect})
  add_test(NAME fracdem_cli.bad_override
           COMMAND ${CMAKE_COMMAND}
                   "-DCMD=$<TARGET_FILE:fracdem>;check;${PROJECT_SOURCE_DIR}/profiles/impact.toml;--set;simulation.sefety=0.1"
                   -DEXPECT_RC=1 "-DSTDERR_REGEX=unknown key 'sefety' \\(did you mean 'safety'\\?\\)"
                   -P ${cli_expect})
  add_test(NAME fracdem_cli.usage_error
           COMMAND ${CMAKE_COMMAND} "-DCMD=$<TARGET_FILE:fracdem>;run;--no-such-option" -DEXPECT_RC=nonzero
                   -P ${cli_expect})
  # A runtime guard stops an unstable run: status 3, the reason on stderr, the files finished
  # with the stopped status.
  add_test(NAME fracdem_cli.run_unstable
           COMMAND ${CMAKE_COMMAND}
                   "-DCMD=$<TARGET_FILE:fracdem>;run;${PROJECT_SOURCE_DIR}/profiles/impact.toml;--out;${cli_runs}/unstable;--set;simulation.dt=1e-4;--set;stage.0.check_interval=10"
                   -DEXPECT_RC=3 "-DSTDERR_REGEX=run stopped: stage 'impact'.*particle"
                   -DPRESENT_FILE=${cli_runs}/unstable/summary.json "-DFILE_REGEX=\"status\": \"stopped"
                   -P ${cli_expect})
  add_test(NAME fracdem_cli.check_default COMMAND fracdem check ${PROJECT_SOURCE_DIR}/profiles/default.toml)
  # Every shipped profile must stay valid as the case format grows.
  foreach(profile impact packing bonded_block)
    add_test(NAME fracdem_cli.check_${profile}
             COMMAND fracdem check ${PROJECT_SOURCE_DIR}/profiles/${profile}.toml)
  endforeach()
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_ucs.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_fracture.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_calib.cmake)
  add_test(NAME fracdem_cli.info COMMAND fracdem info)
  add_test(NAME fracdem_cli.run_impact
           COMMAND ${CMAKE_COMMAND}
                   "-DCMD=$<TARGET_FILE:fracdem>;run;${PROJECT_SOURCE_DIR}/profiles/impact.toml;--out;${cli_runs}/impact"
                   -DEXPECT_RC=0 -DPRESENT_FILE=${cli_runs}/impact/summary.json
                   -DPRESENT_FILE2=${cli_runs}/impact/result.h5 -DPRESENT_FILE3=${cli_runs}/impact/result.xmf
                   -DJSON_KEY=stages -DABSENT_FILE=${cli_runs}/impact/summary.json.tmp
                   "-DFILE_REGEX=\"status\": \"completed\".*\"end_reason\": \"time\"" -P ${cli_expect})
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_files.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_signals.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_sweep.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_accuracy.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_plots.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_load.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_benchside.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_paper.cmake)
  include(${CMAKE_CURRENT_SOURCE_DIR}/tests_stability.cmake)
endif()
