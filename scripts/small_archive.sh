#!/usr/bin/env bash
# Builds an archive of N small recordings for `spinoff batch` throughput
# (issue 14 item 3): the patent-example preset, 10 minutes each (2.88 MB of
# data), seeds 1..N, one folder per recording.
#
#   scripts/small_archive.sh SPINOFF OUT_DIR [N=100]
set -euo pipefail
spinoff=${1:?usage: small_archive.sh SPINOFF OUT_DIR [N]}
out=${2:?usage: small_archive.sh SPINOFF OUT_DIR [N]}
n=${3:-100}
mkdir -p "$out/configs" "$out/archive"
for i in $(seq 1 "$n"); do
  name=$(printf 'rec%03d' "$i")
  cfg="$out/configs/$name.toml"
  printf 'preset = "patent-example"\nduration_s = 600.0\nseed = %d\n' "$i" >"$cfg"
  [ -f "$out/archive/$name/manifest.toml" ] || "$spinoff" simulate -q --out "$out/archive/$name" "$cfg"
done
du -sb "$out/archive"
