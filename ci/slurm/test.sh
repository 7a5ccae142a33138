#!/usr/bin/env bash
# The README's Slurm recipe, verbatim, on a real single-node Slurm cluster
# (ci/slurm/cluster.sh): a job array of `spinoff batch --shard slurm`, a
# dependent `spinoff merge`, a re-submission, and a task cancelled mid-run
# then re-queued. The recipe's blocks are read from README.md between
# `<!-- slurm-recipe: NAME -->` markers, so README and test cannot drift.
#
# Ends with `N passed, 0 failed`; exits 1 on any failed check, printing the
# daemons' logs and keeping the work folder (kept anyway with SLURM_TEST_KEEP=1). Needs root (it runs the
# daemons) and apt (it installs Slurm when missing).
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
limit=${SLURM_TEST_WAIT_S:-120}   # the longest wait for any job, seconds

passed=0 failed=0
ok() { passed=$((passed + 1)); echo "ok   $*"; }
bad() { failed=$((failed + 1)); echo "FAIL $*"; }
check() { local what=$1; shift; if "$@" >/dev/null; then ok "$what"; else bad "$what"; fi; }
die() { bad "$*"; exit 1; }

SLURM_WORK=$(mktemp -d /tmp/spinoff-slurm.XXXXXX)
export SLURM_WORK
# shellcheck source=ci/slurm/cluster.sh
source "$repo/ci/slurm/cluster.sh"
finish() {
  local rc=$?
  set +e
  # A job still held on the FIFO (a failed run): let its read end, then
  # cancel whatever is left on this cluster, before the daemons go.
  # shellcheck disable=SC2016
  [[ -p ${fifo:-} ]] && timeout 2 bash -c ': >"$0"' "$fifo" 2>/dev/null
  if [[ -n ${SLURM_CONF:-} ]] && scontrol ping >/dev/null 2>&1; then
    squeue -h -o %A 2>/dev/null | xargs -r scancel 2>/dev/null
    for _ in $(seq 50); do [[ -z $(squeue -h 2>/dev/null) ]] && break; sleep 0.2; done
  fi
  slurm_stop
  if (( rc != 0 || failed > 0 )); then
    [[ -n ${run:-} && -d $run ]] && for f in "$run"/slurm-*.out; do
      [[ -e $f ]] && { echo "----- $f"; cat "$f"; }
    done
    slurm_logs
    echo "slurm test: FAILED; everything is kept in $SLURM_WORK"
    echo "$passed passed, $failed failed"
    exit 1
  fi
  if [[ -n ${SLURM_TEST_KEEP:-} ]]; then echo "kept: $SLURM_WORK"; else rm -rf "$SLURM_WORK"; fi
  echo "$passed passed, $failed failed"
}
trap finish EXIT

[[ $(id -u) == 0 ]] || die "needs root: it runs slurmctld, slurmd and munged"
t0=$SECONDS
slurm_install || die "BLOCKED: could not install slurmctld slurmd slurm-client munge with apt"
slurm_start || die "BLOCKED: the Slurm cluster did not start (logs below)"
echo "install and start: $((SECONDS - t0)) s"

# The binary the tests built; jobs inherit PATH (sbatch exports the environment).
t0=$SECONDS
(cd "$repo" && cargo build --release --quiet)
echo "cargo build --release: $((SECONDS - t0)) s"
bin_dir=${CARGO_TARGET_DIR:-$repo/target}/release
export PATH=$bin_dir:$PATH
command -v spinoff >/dev/null || die "no spinoff in $bin_dir"

# --- The README's blocks -----------------------------------------------------
recipe() {  # the fenced block after <!-- slurm-recipe: $1 -->
  awk -v name="$1" '
    $0 == "<!-- slurm-recipe: " name " -->" { want = 1; next }
    want && /^```/ { if (inside) exit; inside = 1; next }
    inside { print }' "$repo/README.md"
}
run=$SLURM_WORK/run   # the shared file system's folder the recipe runs in
mkdir -p "$run"
recipe tilt-shards.sh >"$run/tilt-shards.sh"
recipe submit >"$run/submit.sh"
recipe rerun >"$run/rerun.sh"
for f in tilt-shards.sh submit.sh rerun.sh; do
  [[ -s $run/$f ]] || die "README.md has no <!-- slurm-recipe: ${f%.sh} --> block"
done
grep -q -- '--array=0-3' "$run/submit.sh" || die "the README's submit block is not --array=0-3"

# --- An archive: 24 recordings of mixed shapes, and one broken --------------
t0=$SECONDS
archive=$run/archive
sensors=(nav-fog mems ideal ta4265)
dtypes=(f8 f4 i4)
layouts=(gyro-major sample-major)
quantities=(angle rate delta-angle)
for i in $(seq 0 23); do
  rel=site-$((i % 3))/day$((i % 2 + 1))/run$(printf %02d "$i")
  dtype=${dtypes[i % 3]}
  units=""
  [[ $dtype == i4 ]] && units=$'unit = "counts"\ncounts_scale = 1e-6'
  rate=$(( i % 2 + 1 ))
  {
    cat <<TOML
sensor = "${sensors[i % 4]}"
duration_s = $(( 4 + (i % 5) * 2 ))
seed = $((100 + i))
dtype = "$dtype"
layout = "${layouts[(i / 2) % 2]}"
quantity = "${quantities[(i / 3) % 3]}"
$units
[base]
tilt_x_urad = $((10 * i - 100))
tilt_z_urad = 25.0
TOML
    for p in $(seq 1 $(( i % 3 + 1 ))); do   # 1 to 3 pairs: 2, 4 or 6 gyros
      printf '[[gyro]]\nname = "f%d"\nrotation_hz = %d.%d\n' "$p" "$rate" "$p"
      printf '[[gyro]]\nname = "r%d"\nrotation_hz = -%d.%d\n' "$p" "$rate" "$p"
      printf '[[pair]]\nforward = "f%d"\nreverse = "r%d"\n' "$p" "$p"
    done
    (( i % 4 == 3 )) && printf '[[gyro]]\nname = "lone"\nrotation_hz = 0.5\n'  # an odd count
  } >"$SLURM_WORK/sim.toml"
  spinoff --quiet simulate "$SLURM_WORK/sim.toml" -o "$archive/$rel" \
    || die "spinoff simulate failed for $rel: $(cat "$SLURM_WORK/sim.toml")"
done
broken=site-1/day2/truncated
mkdir -p "$archive/$broken"
cp "$archive/site-0/day1/run00/"{manifest.toml,data.npy} "$archive/$broken/"
truncate -s -1000 "$archive/$broken/data.npy"
echo "archive: 25 recordings ($broken truncated) in $((SECONDS - t0)) s"

# The reference: one unsharded run, outside Slurm (exit 1: the broken one).
cd "$run"
set +e; spinoff --quiet batch archive -o "$SLURM_WORK/full" 2>"$SLURM_WORK/full.err"; rc=$?; set -e
check "unsharded batch exits 1 for the broken recording (got $rc)" test "$rc" = 1
[[ -s $SLURM_WORK/full/archive.csv ]] || die "the unsharded run wrote no archive.csv"

# --- Helpers over Slurm ------------------------------------------------------
# Waits until none of the jobs $@ is pending or running (bounded by $limit).
wait_jobs() {
  local t=$SECONDS ids
  ids=$(IFS=,; echo "$*")
  while [[ -n $(squeue -h -j "$ids" 2>/dev/null) ]]; do
    if (( SECONDS - t > limit )); then
      squeue -l
      scontrol show job "$ids" || true
      die "jobs $ids still queued or running after $limit s"
    fi
    sleep 0.25
  done
}
# "STATE EXIT" of a job or array task, e.g. "COMPLETED 0:0".
state() {
  scontrol show job -o "$1" | head -1 \
    | sed -E 's/.* JobState=([A-Z_]+) .* ExitCode=([0-9:]+) .*/\1 \2/'
}
# Job id from sbatch's output: `Submitted batch job N` or --parsable's `N[;cluster]`.
job_id() { grep -Eo '[0-9]+' <<<"$1" | tail -1; }
# Runs a README block as the recipe's shell would, then prints its $jid.
submit() { bash -c "set -e; $(cat "$1")"$'\necho "jid=$jid"'; }
same_csv() { cmp -s "$SLURM_WORK/full/archive.csv" tilt/archive.csv; }

# --- 1. The recipe -----------------------------------------------------------
t1=$SECONDS
out=$(submit submit.sh) || die "the README's submit block failed: $out"
jid=$(grep -Eo '^jid=[0-9]+' <<<"$out" | cut -d= -f2)
mid=$(job_id "$(grep -v '^jid=' <<<"$out")")
[[ -n $jid && -n $mid ]] || die "no job ids in the submit block's output: $out"
wait_jobs "$jid" "$mid"
failing=()
for i in 0 1 2 3; do
  s=$(state "${jid}_$i")
  if grep -q "^FAILED $broken: " "slurm-${jid}_$i.out"; then
    failing+=("$i")
    check "task $i (the broken recording's shard) ended FAILED 1:0 (got $s)" test "$s" = "FAILED 1:0"
  else
    check "task $i ended COMPLETED 0:0 (got $s)" test "$s" = "COMPLETED 0:0"
  fi
  check "task $i ran --shard slurm as $i/4 with --jobs from SLURM_CPUS_PER_TASK" \
    jq -e ".shard == {index: $i, count: 4} and .jobs == $(grep -Eo 'cpus-per-task=[0-9]+' tilt-shards.sh | cut -d= -f2)" \
    "tilt/batch.shard-$i-of-4.json"
done
check "exactly one shard reports the broken recording (shards: ${failing[*]:-none})" test "${#failing[@]}" = 1
if (( ${#failing[@]} == 1 )); then
  check "with its reason (truncated data)" grep -q "^FAILED $broken: .*header says .* bytes of data but the file holds" \
    "slurm-${jid}_${failing[0]}.out"
fi
check "the merge job ran after the array and succeeded ($(state "$mid"))" test "$(state "$mid")" = "COMPLETED 0:0"
check "the merged archive.csv is byte-identical to the unsharded run's" same_csv
check "the shards' results match the unsharded run's" \
  diff -r -q -x batch.json -x 'batch.shard-*' -x summary.json -x archive.csv "$SLURM_WORK/full" tilt
echo "recipe: $((SECONDS - t1)) s"

# --- 2. Re-submitting does nothing -------------------------------------------
t1=$SECONDS
out=$(submit submit.sh) || die "re-submitting failed: $out"
jid2=$(grep -Eo '^jid=[0-9]+' <<<"$out" | cut -d= -f2)
mid2=$(job_id "$(grep -v '^jid=' <<<"$out")")
wait_jobs "$jid2" "$mid2"
for i in 0 1 2 3; do
  check "re-submitted task $i: nothing to do" grep -q '^nothing to do' "slurm-${jid2}_$i.out"
  check "re-submitted task $i: 0 done" grep -Eq '^done +0 ' "slurm-${jid2}_$i.out"
done
check "re-merged archive.csv unchanged" same_csv
echo "re-submission: $((SECONDS - t1)) s"

# --- 3. A node dies: one task cancelled mid-run, re-queued alone --------------
# Task 2 is held mid-run, deterministically, as on a hung file system: one of
# its recordings' manifest.toml is a FIFO that blocks the read. It is
# cancelled while held, the manifest comes back, and the README's re-run
# block re-queues task 2 alone and merges.
t1=$SECONDS
mv tilt tilt.first
victim=$(jq -r '[.recordings[] | select(.status != "failed") | .recording][0] // empty' \
  tilt.first/batch.shard-2-of-4.json)
[[ -n $victim ]] || die "shard 2 of 4 has no recording to hold"
fifo=$run/archive/$victim/manifest.toml
mv "$fifo" "$SLURM_WORK/held-manifest.toml"
mkfifo "$fifo"
out=$(submit submit.sh) || die "submitting failed: $out"
jid3=$(grep -Eo '^jid=[0-9]+' <<<"$out" | cut -d= -f2)
mid3=$(job_id "$(grep -v '^jid=' <<<"$out")")
t=$SECONDS
until [[ $(squeue -h -j "${jid3}_2" -o %T 2>/dev/null) == RUNNING ]]; do
  (( SECONDS - t < limit )) || die "task 2 never started running"
  sleep 0.1
done
sleep 1  # it is now blocked reading $victim's manifest
check "task 2 is still running, held mid-run" test "$(squeue -h -j "${jid3}_2" -o %T)" = RUNNING
scancel "${jid3}_2"
wait_jobs "$jid3" "$mid3"
check "task 2 ended CANCELLED ($(state "${jid3}_2"))" grep -q '^CANCELLED' <<<"$(state "${jid3}_2")"
check "task 2 left no shard report" test ! -e tilt/batch.shard-2-of-4.json
# shellcheck disable=SC2016
check "the merge after the cancel lacks shard 2 (archive.csv differs)" bash -c '! cmp -s "$0" tilt/archive.csv' "$SLURM_WORK/full/archive.csv"
rm "$fifo"
mv "$SLURM_WORK/held-manifest.toml" "$fifo"
fifo=
out=$(jid=$jid3 bash -c "set -e; $(cat rerun.sh)") || die "the README's re-run block failed: $out"
mid4=$(job_id "$out")
wait_jobs "$jid3" "$mid4"
s=$(state "${jid3}_2")
if [[ ${failing[0]:-} == 2 ]]; then want="FAILED 1:0"; else want="COMPLETED 0:0"; fi
check "re-queued task 2 ended $want (got $s)" test "$s" = "$want"
check "re-queued task 2 was shard 2/4" jq -e '.shard == {index: 2, count: 4}' tilt/batch.shard-2-of-4.json
check "its merge succeeded ($(state "$mid4"))" test "$(state "$mid4")" = "COMPLETED 0:0"
check "after the re-queue the merged archive.csv is byte-identical to the unsharded run's" same_csv
check "no staging leftovers in the output" test -z "$(find tilt -name '.*')"
echo "node dies: $((SECONDS - t1)) s"

# --- 4. --shard slurm refuses what is not an array 0..N-1 --------------------
out=$(sbatch --parsable --array=2 tilt-shards.sh) && lone=$(job_id "$out")
out=$(sbatch --parsable --wrap "spinoff batch archive -o never --shard slurm") && plain=$(job_id "$out")
wait_jobs "$lone" "$plain"
check "an array of task 2 alone is refused (exit 2: $(state "${lone}_2"))" test "$(state "${lone}_2")" = "FAILED 2:0"
check "... saying why" grep -q 'SLURM_ARRAY_TASK_MIN is 2, not 0' "slurm-${lone}_2.out"
check "a job that is not an array is refused (exit 2: $(state "$plain"))" test "$(state "$plain")" = "FAILED 2:0"
check "... saying why" grep -q "SLURM_ARRAY_TASK_ID is not set.*job $plain is not an array job" "slurm-$plain.out"
check "... and writes nothing" test ! -e never

echo "slurm test: $((SECONDS - t0)) s after the cluster started"
