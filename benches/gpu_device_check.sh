#!/usr/bin/env bash
# The GPU backend's device check, in one command of at most 8 minutes on a
# machine with a real GPU (written for one NVIDIA H100/H200, 16 cores, 128 GiB):
#   1. builds (release),
#   2. runs the GPU agreement tests with the GPU required,
#   3. generates a large recording (SPINOFF_DEVICE_GIB, default 8 GiB, f32
#      wrapped angle, 16 gyros) on the machine, checks two gyros against the
#      reference, and times the gpu backend (kernel-only with the data
#      resident, end-to-end from the mmap, upload alone) beside the cpu backend,
#   4. runs `spinoff bench` when the binary has it,
# and prints a short table last.
#
# Usage: benches/gpu_device_check.sh            (from anywhere in the repo)
# Without network on the device, build beforehand where the registry is and
# carry the binaries:
#   cargo test --release --no-run --test backends
#   cargo build --release
# then carry target/release/spinoff and the target/release/deps/backends-*
# executable; the script uses them when cargo cannot build offline.
set -uo pipefail
cd "$(dirname "$0")/.."
export SPINOFF_REQUIRE_GPU=1
export SPINOFF_DEVICE_DIR="${SPINOFF_DEVICE_DIR:-${TMPDIR:-/tmp}/spinoff-device-check}"
start=$(date +%s)
elapsed() { echo "$(( $(date +%s) - start )) s"; }
status=0

echo "== device"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>/dev/null || echo "(no nvidia-smi)"
nproc; free -g | head -2

echo "== build ($(elapsed))"
if command -v cargo >/dev/null && cargo build --release --offline --quiet 2>/dev/null \
   && cargo test --release --offline --no-run --quiet --test backends 2>/dev/null; then
  echo "built"
else
  echo "cargo could not build offline; using carried binaries"
fi
newest() { ls -t target/release/deps/"$1"-* 2>/dev/null | grep -v '\.d$' | head -1; }
backends=$(newest backends)
if [[ -z "$backends" ]]; then
  echo "FAIL: no backends test binary under target/release/deps"
  exit 1
fi

echo "== GPU agreement tests on the device ($(elapsed))"
if timeout 150 "$backends" gpu:: --test-threads 4 2>&1 | grep -v XDG_RUNTIME_DIR | tee /tmp/gpu_agreement.log | tail -20; then :; fi
grep -q "test result: ok" /tmp/gpu_agreement.log || { echo "FAIL: agreement tests"; status=1; }

echo "== large recording ($(elapsed))"
timeout 240 "$backends" gpu_device::large_recording_bench --ignored --nocapture --test-threads 1 2>&1 | grep -v XDG_RUNTIME_DIR | tee /tmp/gpu_device.log | grep -v '^|'
grep -q "test result: ok" /tmp/gpu_device.log || { echo "FAIL: large recording"; status=1; }

if [[ -x target/release/spinoff ]] && target/release/spinoff bench --help >/dev/null 2>&1; then
  echo "== spinoff bench ($(elapsed))"
  timeout 90 target/release/spinoff bench 2>&1 | grep -v XDG_RUNTIME_DIR | tail -25 || echo "(spinoff bench failed or timed out)"
fi

echo
echo "== summary ($(elapsed) in all)"
grep -E '^(\||== gpu device check)' /tmp/gpu_device.log || true
grep -E '^test result' /tmp/gpu_agreement.log | sed 's/^/agreement tests: /' || true
[[ $status == 0 ]] && echo "DEVICE CHECK PASSED" || echo "DEVICE CHECK FAILED"
exit $status
