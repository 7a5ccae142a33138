#!/usr/bin/env bash
# Times the cpu kernel of several spinoff builds side by side: ROUNDS
# interleaved rounds over every recording given, each build's
# `spinoff bench --backend cpu --no-end-to-end --runs RUNS` in turn, so that
# a change of the machine's read bandwidth hits every build alike. Prints
# one line per round, recording and build: the median run's seconds, its
# GB/s and share of the read bandwidth measured in the same invocation.
#
#   scripts/kernel_rounds.sh "OLD NEW ..." RECORDING.toml [RECORDING.toml ...]
#
# ROUNDS (default 3) and RUNS (default 7) from the environment.
set -euo pipefail
bins=($1); shift
rounds=${ROUNDS:-3}; runs=${RUNS:-7}
for r in $(seq 1 "$rounds"); do
  for rec in "$@"; do
    for b in "${bins[@]}"; do
      # "cpu kernel GB/s (min–max) seconds of-read cpu-s"
      read -r -a f <<< "$("$b" bench --backend cpu --runs "$runs" --no-end-to-end --input "$rec" 2>&1 | grep -E '^cpu kernel')"
      printf 'round %s  %-40s %-22s %s s  %s GB/s %s  %s of read  %s cpu-s\n' \
        "$r" "$(basename "$rec" .toml)" "$(basename "$b")" "${f[4]}" "${f[2]}" "${f[3]}" "${f[5]}" "${f[6]}"
    done
  done
done
