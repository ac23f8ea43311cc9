# CLI tests of the fracture cell (issue 11): the embedment profile validates and builds, and bad
# proppant and measure keys are refused with exit 1 naming the file, line and key.
# Included from apps/CMakeLists.txt inside its BUILD_TESTING block (cli_expect set).
add_test(NAME fracdem_cli.check_embedment
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${PROJECT_SOURCE_DIR}/profiles/embedment.toml"
                 -DEXPECT_RC=0 -P ${cli_expect})
# 12 kg/m^2 of sand needs a solid fraction 1.4 of the 3.2 mm gap.
add_test(NAME fracdem_cli.concentration_must_fit_gap
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${PROJECT_SOURCE_DIR}/profiles/embedment.toml;--set;generate.1.concentration=\"12 kg/m^2\""
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=embedment.toml:[0-9]+: \\[\\[generate\\]\\] #2: concentration 12 kg/m\\^2.*expected at most 0.64"
                 -P ${cli_expect})
add_test(NAME fracdem_cli.sieve_range_must_exist
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${PROJECT_SOURCE_DIR}/profiles/embedment.toml;--set;generate.1.sieve=\"20/41\""
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=key 'sieve' = '20/41': expected a mesh range"
                 -P ${cli_expect})
add_test(NAME fracdem_cli.fracture_platen_must_be_a_wall
         COMMAND ${CMAKE_COMMAND}
                 "-DCMD=$<TARGET_FILE:fracdem>;check;${PROJECT_SOURCE_DIR}/profiles/embedment.toml;--set;measure.fracture_platen=\"lid\""
                 -DEXPECT_RC=1 "-DSTDERR_REGEX=key 'fracture_platen' = 'lid': expected the name of a \\[\\[wall\\]\\]"
                 -P ${cli_expect})
