# Signals, resume keys, extreme values, names (issue 9 items 2, 6, 7, 8). Included from
# apps/CMakeLists.txt inside if(BUILD_TESTING), where cli_expect and cli_runs are set.
set(signals_script ${PROJECT_SOURCE_DIR}/tests/cli_signals.sh)
set(default_case ${PROJECT_SOURCE_DIR}/profiles/default.toml)
set(impact_case ${PROJECT_SOURCE_DIR}/profiles/impact.toml)
# SIGTERM/SIGINT/SIGHUP on a stepping run: the exit status 128+signal, the status in every file,
# a final checkpoint (SIGTERM: resumed to the uninterrupted run's final state bit for bit); two
# signals at once end the run on the spot.
foreach(mode term int hup twice)
  add_test(NAME fracdem_cli.signal_${mode}
           COMMAND bash ${signals_script} $<TARGET_FILE:fracdem> ${default_case}
                   ${cli_runs}/signal_${mode} ${mode})
  set_tests_properties(fracdem_cli.signal_${mode} PROPERTIES TIMEOUT 120)
endforeach()
add_test(NAME fracdem_cli.resume_keys
         COMMAND ${CMAKE_COMMAND} -DFRACDEM=$<TARGET_FILE:fracdem> -DPROFILE=${impact_case}
                 -DMORE=${PROJECT_SOURCE_DIR}/tests/data/impact_then_rest.toml
                 -DDIR=${cli_runs}/resume_keys -P ${PROJECT_SOURCE_DIR}/tests/cli_resume_keys.cmake)
# dt = 1e-30: "at most 0 steps" from check and a run that never ended; now both refuse it.
add_test(NAME fracdem_cli.check_tiny_dt
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${impact_case};--set;simulation.dt=1e-30"
                 -DEXPECT_RC=1
                 "-DSTDERR_REGEX=impact\\.toml:[0-9]+: \\[\\[stage\\]\\] #1 'impact': time = 0\\.0004 s at dt = 1e-30 s needs 4e\\+26 steps"
                 -P ${cli_expect})
add_test(NAME fracdem_cli.run_tiny_dt
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;run;${impact_case};--out;${cli_runs}/tiny_dt;--set;simulation.dt=1e-30"
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=more than the 1e\\+10 a stage may take"
                 -DABSENT_FILE=${cli_runs}/tiny_dt/summary.json -P ${cli_expect})
set_tests_properties(fracdem_cli.run_tiny_dt PROPERTIES TIMEOUT 30)
add_test(NAME fracdem_cli.check_huge_stiffness
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${impact_case};--set;material.grain.kn=1e308"
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=key 'kn' = 1e\\+308: expected a magnitude between 1e-50 and 1e50"
                 -P ${cli_expect})
# Names: check refuses what run would (a '/' in a wall name made run exit 4), and a newline.
add_test(NAME fracdem_cli.check_wall_name_slash
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${default_case};--set;wall.0.name=a/b"
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=\\[\\[wall\\]\\] #1: key 'name' = 'a/b': expected a name of 1 to 64"
                 -P ${cli_expect})
add_test(NAME fracdem_cli.check_wall_name_newline
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${default_case};--set;wall.0.name=\"a\\nb\""
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=key 'name' = .*expected a name of 1 to 64" -P ${cli_expect})
