# A calibration trial is `fracdem run` of the case with the trial's --set overrides: runs one
# trial (--max-iterations 1), replays its recorded sets with `fracdem run`, and requires the
# same E, nu and UCS to all 17 digits. Variables: FRACDEM, CASE, DIR, SETS (a ;-list of the
# user's --set options, each "--set;key=value").
file(REMOVE_RECURSE "${DIR}")
execute_process(COMMAND ${FRACDEM} calibrate ${CASE} --target E=30GPa,nu=0.25,ucs=120MPa
                        --max-iterations 1 --out ${DIR}/calibrate -t 1 ${SETS}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 3)
  message(FATAL_ERROR "calibrate: status ${rc}, expected 3 (not converged)\n${out}\n${err}")
endif()
file(READ "${DIR}/calibrate/calibration.json" cal)
string(JSON n LENGTH "${cal}" history 0 sets)
set(replay "")
math(EXPR last "${n} - 1")
foreach(k RANGE ${last})
  string(JSON s GET "${cal}" history 0 sets ${k})
  list(APPEND replay --set "${s}")
endforeach()
execute_process(COMMAND ${FRACDEM} run ${CASE} --out ${DIR}/run -t 1 ${SETS} ${replay}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "run: status ${rc}\n${out}\n${err}")
endif()
file(READ "${DIR}/run/summary.json" sum)
foreach(pair "young_modulus_Pa;young_modulus_Pa" "poisson_ratio;poisson_ratio" "ucs_Pa;ucs_Pa")
  list(GET pair 0 ckey)
  list(GET pair 1 skey)
  string(JSON a GET "${cal}" history 0 measured ${ckey})
  string(JSON b GET "${sum}" ${skey})
  if(NOT a STREQUAL b)
    message(FATAL_ERROR "${ckey}: calibrate trial ${a}, fracdem run ${b}")
  endif()
endforeach()
