#!/usr/bin/env bash
# Runs each fuzz target in turn, one process at a time, for 10^6 executions or SECONDS seconds,
# whichever comes first; logs in fuzz/logs/TARGET.log, the last lines of each printed.
set -uo pipefail
cd "$(dirname "$0")"
seconds=${SECONDS_PER_TARGET:-1800}
mkdir -p logs
for target in ${TARGETS:-bvh expmap_text run_json model_file}; do
    max_len=50000
    [ "$target" = model_file ] && max_len=60000
    nice -n 10 cargo +nightly fuzz run "$target" "corpus/$target" -- \
        -runs=1000000 -max_total_time="$seconds" -max_len=$max_len -rss_limit_mb=2048 \
        -print_final_stats=1 > "logs/$target.log" 2>&1
    echo "$target: exit $?"
    grep -E "^Done|stat::number_of_executed_units|stat::average_exec_per_sec|ERROR|panicked" "logs/$target.log"
done
