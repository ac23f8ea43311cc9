# Runtime guards of the stability stress tests (issue 13, item 2): injected NaN, an absurd time
# step and a particle shot out of the box end with the expected status and message. Included
# from apps/CMakeLists.txt inside if(BUILD_TESTING), where cli_expect and cli_runs are set.
set(stab_impact ${PROJECT_SOURCE_DIR}/profiles/impact.toml)
set(stab_block ${PROJECT_SOURCE_DIR}/profiles/bonded_block.toml)
# A NaN from the command line is bad input (status 1), refused before the run, naming the
# override, the entry and the key.
add_test(NAME fracdem_cli.stability_nan_velocity
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;run;${stab_impact};--out;${cli_runs}/stab_nan;--set;generate.0.velocity=[nan, 0, 0]"
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=--set generate.0.velocity=\\[nan, 0, 0\\]: \\[\\[generate\\]\\] #1: key 'velocity' = nan: expected component 0 to be a value a number, finite"
                 -DABSENT_FILE=${cli_runs}/stab_nan/summary.json -P ${cli_expect})
add_test(NAME fracdem_cli.stability_nan_dt
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${stab_impact};--set;simulation.dt=nan"
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=key 'dt'" -P ${cli_expect})
# An absurd fixed step on the bonded block (10 us, ~30x its Δt_crit): the run goes unstable and
# a guard stops it (status 3), the message names the stage, the particle and the fixed dt to
# lower; the summary says stopped.
add_test(NAME fracdem_cli.stability_absurd_dt
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;run;${stab_block};--out;${cli_runs}/stab_dt;--set;simulation.dt=1e-5;--set;stage.0.check_interval=10"
                 -DEXPECT_RC=3
                 "-DSTDERR_REGEX=run stopped: stage 'seat'.*particle.*the fixed dt = 1e-05 s may exceed the critical step: lower \\[simulation\\] dt"
                 -DPRESENT_FILE=${cli_runs}/stab_dt/summary.json "-DFILE_REGEX=\"status\": \"stopped"
                 -P ${cli_expect})
# A safety factor above 1 is refused before the run (the estimate is the limit itself).
add_test(NAME fracdem_cli.stability_absurd_safety
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${stab_block};--set;simulation.safety=5"
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=--set simulation.safety=5: \\[simulation\\]: key 'safety' = 5: expected a value in \\(0, 1\\]" -P ${cli_expect})
# A grain shot upwards at 1 km/s leaves the open box: status 3, naming the particle, the axis
# and the remedy.
add_test(NAME fracdem_cli.stability_shot_out_of_the_box
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;run;${stab_impact};--out;${cli_runs}/stab_shot;--set;generate.0.velocity=[0, 0, \"1 km/s\"]"
                 -DEXPECT_RC=3
                 "-DSTDERR_REGEX=run stopped: stage 'impact', step [0-9]+, t = [0-9.e-]+ s: particle 0 left the \\[domain\\] box along axis 2 at [0-9.e-]+ m; close the box with walls or enlarge it"
                 -DPRESENT_FILE=${cli_runs}/stab_shot/summary.json "-DFILE_REGEX=\"status\": \"stopped"
                 -P ${cli_expect})
