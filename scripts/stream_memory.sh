#!/usr/bin/env bash
# Peak RSS of `spinoff process` (default options) against the recording's
# size: all-zero gyro-major f32 recordings of 64 gyros at 2 rotations/s
# (h = 25) with 32 counter-rotating pairs, of 1, 4 and 16 GiB, made as sparse
# files (header written, then truncated to size: no disk used for the data).
#
#   scripts/stream_memory.sh OLD_BINARY NEW_BINARY [WORK_DIR] [SIZES_GIB...]
#
# Prints, per size and binary, the wall time, the peak RSS, the peak less
# the mapped input (the data file, which `process` maps in whole when it is
# under half the memory; above, only the pages in use are resident, so this
# difference means nothing) and the peak of the anonymous memory alone
# (RssAnon, polled every 0.2 s: what grows with the rows). OLD runs under a 20 GiB address-space limit
# (`ulimit -v`), so that where it would need more memory than the machine has
# it fails alone instead of pushing the machine out of memory. The recordings
# and results are deleted afterwards.
set -euo pipefail
old=$(realpath "$1"); new=$(realpath "$2")
work=${3:-$(mktemp -d)}
shift 3 || true
sizes=("$@"); [ ${#sizes[@]} -gt 0 ] || sizes=(1 4 16)
mkdir -p "$work"
cd "$work"
for k in "${sizes[@]}"; do
  python3 - "$k" <<'PY'
import sys
k = int(sys.argv[1]); n = 4194304 * k; g = 64
hdr = "{'descr': '<f4', 'fortran_order': False, 'shape': (%d, %d), }" % (g, n)
h = b'\x93NUMPY\x01\x00' + (118).to_bytes(2, 'little') + (hdr + ' ' * (117 - len(hdr)) + '\n').encode()
assert len(h) == 128
with open(f'zero-{k}g.npy', 'wb') as f:
    f.write(h); f.truncate(128 + g * n * 4)
m = [f'data = "zero-{k}g.npy"', 'layout = "gyro-major"', 'sample_rate_hz = 100.0',
     'quantity = "angle"', 'unit = "rad"', 'wrap = true', '']
for i in range(g):
    m += ['[[gyro]]', f'name = "g{i}"', f'rotation_hz = {2.0 if i % 2 == 0 else -2.0}',
          f'phase0_deg = {37.0 * i % 360}', '']
for i in range(g // 2):
    m += ['[[pair]]', f'forward = "g{2 * i}"', f'reverse = "g{2 * i + 1}"', '']
open(f'zero-{k}g.toml', 'w').write('\n'.join(m))
PY
  input=$(( 64 * 4194304 * k * 4 ))
  for which in old new; do
    bin=$old; [ $which = new ] && bin=$new
    rm -rf "out-$which-$k"
    set +e
    limit=unlimited; [ $which = old ] && limit=$((20 << 20))
    ( ulimit -v $limit; exec /usr/bin/time -v "$bin" process "zero-${k}g.toml" --out "out-$which-$k" --quiet ) 2> "time-$which-$k.txt" &
    tpid=$!
    anon=0
    while kill -0 $tpid 2>/dev/null; do
      for p in $(pgrep -P $tpid); do
        a=$(awk '/RssAnon/ {print $2}' /proc/$p/status 2>/dev/null || echo 0)
        [ -n "$a" ] && [ "$a" -gt "$anon" ] && anon=$a
      done
      sleep 0.2
    done
    wait $tpid
    rc=$?
    set -e
    rss=$(awk -F: '/Maximum resident/ {gsub(/ /, "", $2); print $2}' "time-$which-$k.txt")
    wall=$(awk '/Elapsed \(wall clock\)/ {print $NF}' "time-$which-$k.txt")
    awk -v k="$k" -v w="$which" -v rc="$rc" -v wall="$wall" -v rss="$rss" -v input="$input" -v anon="$anon" 'BEGIN {
      printf "%s GiB %s: exit %s, wall %s, peak RSS %.2f GB, less the input %.2f GB, peak RssAnon %.2f GB\n",
        k, w, rc, wall, rss * 1024 / 1e9, (rss * 1024 - input) / 1e9, anon * 1024 / 1e9 }'
    [ $rc -eq 0 ] || grep -iE "memory|error|killed" "time-$which-$k.txt" | head -3 || true
    rm -rf "out-$which-$k"
  done
  rm -f "zero-${k}g.npy" "zero-${k}g.toml"
done
