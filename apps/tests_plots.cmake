# CLI tests of `fracdem plot` (issue 11 item 4). Included from apps/CMakeLists.txt inside
# if(BUILD_TESTING), where cli_runs is set. A small fracture cell is run once (the fixture);
# the figures of a fracture cell are 7, those of any run 4 (tests/cli_plots.sh says which).
set(plots_script ${PROJECT_SOURCE_DIR}/tests/cli_plots.sh)
set(plots_case ${PROJECT_SOURCE_DIR}/tests/data/plot_cell_small.toml)
set(plots_run ${cli_runs}/plot_cell_small)
add_test(NAME fracdem_cli.plot_run
         COMMAND bash ${plots_script} $<TARGET_FILE:fracdem> ${plots_case} ${plots_run} run)
set_tests_properties(fracdem_cli.plot_run PROPERTIES FIXTURES_SETUP plot_run TIMEOUT 120)
# ParaView is optional: its render is tested only where pvbatch (and, without a display,
# xvfb-run) was found at configure time; elsewhere the test is listed as disabled.
find_program(FRACDEM_PVBATCH pvbatch)
find_program(FRACDEM_XVFB_RUN xvfb-run)
foreach(mode figures plain no_pvbatch paraview)
  add_test(NAME fracdem_cli.plot_${mode}
           COMMAND bash ${plots_script} $<TARGET_FILE:fracdem> ${plots_case} ${plots_run} ${mode})
  # One after the other: each mode rewrites the run folder's figures.
  set_tests_properties(fracdem_cli.plot_${mode} PROPERTIES FIXTURES_REQUIRED plot_run
                       RESOURCE_LOCK plot_run TIMEOUT 120)
endforeach()
if(NOT FRACDEM_PVBATCH OR NOT (FRACDEM_XVFB_RUN OR DEFINED ENV{DISPLAY}))
  message(STATUS "pvbatch (ParaView) or xvfb-run not found: fracdem_cli.plot_paraview disabled")
  set_tests_properties(fracdem_cli.plot_paraview PROPERTIES DISABLED TRUE)
endif()
