# Same answers on every CPU (issue 13 item 3): the kernels' spread of E, nu, UCS and broken bonds
# on a tiny UCS specimen stays below the seed-to-seed spread (margins derived in the script).
add_test(NAME fracdem_cli.kernel_spread_below_seed_spread
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/accuracy/kernel_spread_check.py
                 $<TARGET_FILE:fracdem> ${PROJECT_SOURCE_DIR}/profiles/ucs_oil_shale.toml
                 ${cli_runs}/kernel_spread)
# The sweeps of ./fracdem bench accuracy stay valid sweeps of the given number of cases: --emit
# reads every case through the case reader (a misspelt key or stage name fails) and runs none.
foreach(sweep_cases impact:17 ucs:27 ucs_threads:1 ucs_features:1 ucs_reference_scalar:1
                    embedment_reference:1 embedment_reference_scalar:1
                    embedment:22 embedment_threads:1)
  string(REPLACE ":" ";" pair "${sweep_cases}")
  list(GET pair 0 sweep)
  list(GET pair 1 cases)
  math(EXPR last "${cases} - 1")
  add_test(NAME fracdem_cli.check_accuracy_${sweep}
           COMMAND bash -c "rm -rf \"$1\" && \"$0\" sweep \"$2\" --out \"$1\" --emit slurm && grep -q '^#SBATCH --array=0-${last}$' \"$1/sweep.slurm\""
                   $<TARGET_FILE:fracdem> ${cli_runs}/accuracy_${sweep}
                   ${PROJECT_SOURCE_DIR}/bench/accuracy/${sweep}.toml)
endforeach()
