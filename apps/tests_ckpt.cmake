# Damaged and edited checkpoints at the driver (issue Step 5, items 1 and 8): a resume from one
# exits 1 naming the file, the dataset or attribute and the reason.
add_executable(checkpoint_edit ${PROJECT_SOURCE_DIR}/tests/fuzz/checkpoint_edit_tool.cpp)
target_link_libraries(checkpoint_edit PRIVATE fracdem::core fracdem_warnings)
add_test(NAME fracdem_cli.resume_refuses_damaged_checkpoints
         COMMAND ${CMAKE_COMMAND} -DFRACDEM=$<TARGET_FILE:fracdem> -DEDIT=$<TARGET_FILE:checkpoint_edit>
                 -DCASE=${PROJECT_SOURCE_DIR}/profiles/impact.toml -DDIR=${cli_runs}/damaged_checkpoints
                 -P ${PROJECT_SOURCE_DIR}/tests/cli_ckpt.cmake)
