# The output folder and its files (issue 9, items 3, 4, 5 and the read-only folder of item 8):
# shell scripts under tests/ that start runs, stop them, plant files and fill small disks.
set(files_script ${PROJECT_SOURCE_DIR}/tests/cli_files.sh)
foreach(mode two_runs stale_lock symlinks old_outputs read_only)
  add_test(NAME fracdem_cli.files_${mode}
           COMMAND bash ${files_script} ${mode} $<TARGET_FILE:fracdem> ${PROJECT_SOURCE_DIR}/profiles
                   ${cli_runs}/files_${mode})
  set_tests_properties(fracdem_cli.files_${mode} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
endforeach()

# A full disk at four moments (tmpfs sizes, then per-file limits for ulimit -f where mounting is
# not allowed; found by trying sizes on the impact profile, whose run takes 0.15 s): an interval
# checkpoint, a frame, the result file's close (the metadata flush) and the final checkpoint
# (the SIGSEGV of the issue).
set(disk_script ${PROJECT_SOURCE_DIR}/tests/cli_disk_full.sh)
set(impact_case ${PROJECT_SOURCE_DIR}/profiles/impact.toml)
set(disk_checkpoint "closing checkpoint '.*checkpoint_0+[1-9][0-9]*\\.h5\\.tmp'" 256k,512k 40k
    --set checkpoint.interval=200)
set(disk_frame "writing frame [0-9]+ to" 64k,256k 64k,256k --set output.frame_interval=10
    --set checkpoint.at_end=false)
set(disk_result_close "closing (the result file|series)" 64k,128k,160k 64k,128k
    --set checkpoint.at_end=false)
set(disk_final_checkpoint "closing checkpoint '.*checkpoint_final\\.h5\\.tmp'" 16k,32k 40k)
foreach(moment checkpoint frame result_close final_checkpoint)
  add_test(NAME fracdem_cli.disk_full_${moment}
           COMMAND bash ${disk_script} $<TARGET_FILE:fracdem> ${impact_case}
                   ${cli_runs}/disk_full_${moment} ${disk_${moment}})
  set_tests_properties(fracdem_cli.disk_full_${moment} PROPERTIES TIMEOUT 120)
endforeach()
