# Same answers on every CPU (issue 13 item 3): the kernels' spread of E, nu, UCS and broken bonds
# on a tiny UCS specimen stays below the seed-to-seed spread (margins derived in the script).
add_test(NAME fracdem_cli.kernel_spread_below_seed_spread
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/accuracy/kernel_spread_check.py
                 $<TARGET_FILE:fracdem> ${PROJECT_SOURCE_DIR}/profiles/ucs_oil_shale.toml
                 ${cli_runs}/kernel_spread)
