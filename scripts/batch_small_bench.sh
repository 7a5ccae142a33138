#!/usr/bin/env bash
# Issue 14 item 3: `spinoff batch` over many small recordings against
# `spinoff process` on one large one, both as GB/s of input (input bytes /
# wall), side by side, REPS times each, interleaved, with default output
# options and with --no-csv --no-plot.
#
#   scripts/batch_small_bench.sh SPINOFF ARCHIVE LARGE_MANIFEST WORK_DIR [REPS=3]
#
# ARCHIVE: e.g. from scripts/small_archive.sh; LARGE_MANIFEST: e.g. the
# bench recording bench-v1-64x4194304-f4-gm-2hz.toml (1.07 GB). Prints one
# line per run and the medians; results go to WORK_DIR (deleted per run).
set -euo pipefail
bin=$(realpath "$1"); archive=$(realpath "$2"); large=$(realpath "$3"); work=$4
reps=${5:-3}
mkdir -p "$work"
archive_bytes=$(find "$archive" -name '*.npy' -printf '%s\n' | awk '{s+=$1} END {print s}')
large_data=$(dirname "$large")/$(sed -n 's/^data *= *"\(.*\)"/\1/p' "$large")
large_bytes=$(stat -c %s "$large_data")
wall() { local t0 t1; t0=$(date +%s.%N); "$@" >/dev/null; t1=$(date +%s.%N); echo "$t1 - $t0" | bc -l; }
echo "uptime: $(uptime)"
echo "archive: $archive_bytes bytes of .npy; large: $large_bytes bytes"
declare -A runs
for rep in $(seq 1 "$reps"); do
  for opts in "" "--no-csv --no-plot"; do
    key=${opts:-default}
    rm -rf "$work/p"
    # shellcheck disable=SC2086
    s=$(wall "$bin" process -q $opts --out "$work/p" "$large")
    gbs=$(echo "$large_bytes / $s / 1e9" | bc -l)
    printf 'process %-18s %7.3f s %6.3f GB/s\n' "$key" "$s" "$gbs"
    runs["process $key"]+="$gbs "
    rm -rf "$work/b"
    # shellcheck disable=SC2086
    s=$(wall "$bin" batch -q $opts --out "$work/b" "$archive")
    gbs=$(echo "$archive_bytes / $s / 1e9" | bc -l)
    printf 'batch   %-18s %7.3f s %6.3f GB/s\n' "$key" "$s" "$gbs"
    runs["batch $key"]+="$gbs "
  done
done
rm -rf "$work/p" "$work/b"
median() { tr ' ' '\n' | grep . | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
for key in default "--no-csv --no-plot"; do
  p=$(echo "${runs["process $key"]}" | median); b=$(echo "${runs["batch $key"]}" | median)
  lo=$(echo "${runs["batch $key"]}" | tr ' ' '\n' | grep . | sort -g | head -1)
  hi=$(echo "${runs["batch $key"]}" | tr ' ' '\n' | grep . | sort -g | tail -1)
  printf 'median %-18s process %.3f GB/s, batch %.3f GB/s (%.3f–%.3f): batch/process %.0f %%\n' \
    "$key" "$p" "$b" "$lo" "$hi" "$(echo "100 * $b / $p" | bc -l)"
done
echo "uptime: $(uptime)"
