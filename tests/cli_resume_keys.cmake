# What a resume may change and how --set overrides are recorded (issue 9 items 2 and 8).
# Variables: FRACDEM, PROFILE (profiles/impact.toml), MORE (tests/data/impact_then_rest.toml), DIR.
function(run_fracdem expect_rc)
  execute_process(COMMAND ${FRACDEM} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out
                  ERROR_VARIABLE err)
  if(NOT rc STREQUAL expect_rc)
    message(FATAL_ERROR "fracdem ${ARGN}: exit status ${rc}, expected ${expect_rc}\n${err}")
  endif()
  set(err "${err}" PARENT_SCOPE)
endfunction()
function(expect_match text regex what)
  if(NOT text MATCHES "${regex}")
    message(FATAL_ERROR "${what} does not match '${regex}':\n${text}")
  endif()
endfunction()

file(REMOVE_RECURSE ${DIR})
run_fracdem(0 run ${PROFILE} --out ${DIR}/first --set checkpoint.interval=2000)
# The overrides are recorded in summary.json, case.toml (which reproduces the run) and /meta.
file(READ ${DIR}/first/summary.json summary)
expect_match("${summary}" "\"overrides\": \\[\"checkpoint.interval=2000\"\\]" summary.json)
file(READ ${DIR}/first/case.toml case_record)
expect_match("${case_record}" "#   --set checkpoint.interval=2000\n.*interval = 2000" case.toml)
run_fracdem(0 check ${DIR}/first/case.toml)
execute_process(COMMAND h5dump -a /meta/overrides ${DIR}/first/result.h5 OUTPUT_VARIABLE meta)
expect_match("${meta}" "checkpoint.interval=2000" "result.h5 /meta/overrides")
execute_process(COMMAND h5dump -d /case ${DIR}/first/result.h5 OUTPUT_VARIABLE case_h5)
expect_match("${case_h5}" "--set checkpoint.interval=2000" "result.h5 /case")

# Keys the saved state would silently overrule are refused, each named with both values.
set(cp ${DIR}/first/checkpoint_0000002000.h5)
run_fracdem(1 run ${PROFILE} --out ${DIR}/changed --resume ${cp} --set simulation.gravity=[0,0,-9.81]
            "--set" "generate.0.velocity=[\"0.3 m/s\",0,0]" "--set" "stage.0.time=\"0.5 ms\"")
expect_match("${err}" "simulation.gravity = \\(not set: the default\\) in the checkpoint's case, \\[ 0, 0, -9.81[0-9]* \\] now" stderr)
expect_match("${err}" "generate.0.velocity = \\[ '0.25 m/s', 0, 0 \\] in the checkpoint's case, \\[ '0.3 m/s', 0, 0 \\] now" stderr)
expect_match("${err}" "stage.0.time = '0.4 ms' in the checkpoint's case, '0.5 ms' now" stderr)
if(EXISTS ${DIR}/changed/summary.json)
  message(FATAL_ERROR "a refused resume left a summary")
endif()
# Output settings and threads may change.
run_fracdem(0 run ${PROFILE} --out ${DIR}/outputs --resume ${cp} --set output.series_interval=10
            --threads 1)

# A completed run's final checkpoint has nothing left to resume in the same case ...
run_fracdem(1 run ${PROFILE} --out ${DIR}/again --resume ${DIR}/first/checkpoint_final.h5)
expect_match("${err}" "completed its last stage \\(#1 'impact'\\), so there is nothing to resume" stderr)
# ... and with a stage added it runs that stage only, from the final state.
run_fracdem(0 run ${MORE} --out ${DIR}/more --resume ${DIR}/first/checkpoint_final.h5)
file(READ ${DIR}/more/summary.json more)
string(JSON n LENGTH "${more}" stages)
string(JSON name GET "${more}" stages 0 name)
string(JSON steps GET "${more}" stages 0 steps)
if(NOT n EQUAL 1 OR NOT name STREQUAL "rest" OR NOT steps EQUAL 100)
  message(FATAL_ERROR "resuming the final checkpoint ran ${n} stages (first '${name}', ${steps} steps); expected 'rest' alone, 100 steps:\n${more}")
endif()

# A FIFO given as the checkpoint is refused, not blocked on (the TIMEOUT catches a hang).
execute_process(COMMAND mkfifo ${DIR}/fifo.h5)
execute_process(COMMAND ${FRACDEM} run ${PROFILE} --out ${DIR}/fifo --resume ${DIR}/fifo.h5
                RESULT_VARIABLE rc ERROR_VARIABLE err TIMEOUT 20)
if(NOT rc STREQUAL "1" OR NOT err MATCHES "fifo.h5: not a regular file")
  message(FATAL_ERROR "--resume of a FIFO: exit status ${rc}, expected 1 naming it:\n${err}")
endif()
