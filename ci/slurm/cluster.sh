# shellcheck shell=bash
# A single-node Slurm cluster for CI, sourced by ci/slurm/test.sh.
#
#   slurm_install   Debian 12's slurmctld, slurmd, slurm-client, munge (and jq) with apt
#   slurm_start     munged, slurmctld and slurmd under $SLURM_WORK, as root, no
#                   systemd: proctrack/linuxproc, task/none, no cgroups; the
#                   node is this machine as `slurmd -C` sees it (real CPU count
#                   and memory), generated at run time (CI's hostname varies)
#   slurm_stop      stops exactly the daemons slurm_start started
#   slurm_logs      prints every daemon's log (call it when something failed)
#
# Clients find the cluster through SLURM_CONF, exported by slurm_start.
# Accounting (sacct) needs slurmdbd and a MySQL server, so there is none:
# finished jobs stay visible to `scontrol show job` for MinJobAge seconds.
# Two settings only make CI quicker: cred_expire=10 (a re-queued job waits
# cred_expire + 1 s before it may start again; Slurm's default is 120) and
# batch_sched_delay=0 with sched_interval=1 (a task starts as soon as one ends
# or becomes eligible; Slurm waits up to 3 s and 60 s).

: "${SLURM_WORK:?set SLURM_WORK to an empty folder}"
SLURM_PORT_BASE=${SLURM_PORT_BASE:-6817}  # slurmctld's port; slurmd's is the next
SLURM_PIDS=()

slurm_say() { echo "slurm: $*" >&2; }

slurm_install() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null \
     && command -v sbatch >/dev/null && command -v munged >/dev/null && command -v jq >/dev/null; then
    return 0
  fi
  command -v apt-get >/dev/null || { slurm_say "no apt-get: cannot install Slurm"; return 1; }
  slurm_say "installing slurmctld slurmd slurm-client munge jq (apt)"
  apt-get update -qq || return 1
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    slurmctld slurmd slurm-client munge jq >/dev/null || return 1
}

# Waits up to $1 seconds for command $2... to succeed.
slurm_wait_for() {
  local limit=$1; shift
  local t0=$SECONDS
  until "$@" >/dev/null 2>&1; do
    (( SECONDS - t0 < limit )) || return 1
    sleep 0.2
  done
}

slurm_start() {
  local w=$SLURM_WORK host node
  mkdir -p "$w/etc" "$w/log" "$w/state" "$w/spool" "$w/munge"
  host=$(hostname -s)

  # munge: Slurm's authentication. Its own socket, key and log under $w, run
  # as the munge user (setpriv execs it, so $! is munged itself); munged
  # refuses a key others can read and a socket folder others cannot enter.
  chmod 0755 "$w"
  install -o munge -g munge -m 0755 -d "$w/munge"
  install -o munge -g munge -m 0700 -d "$w/munge/key"
  if [[ -s /etc/munge/munge.key ]]; then  # the munge package makes one
    install -o munge -g munge -m 0600 /etc/munge/munge.key "$w/munge/key/munge.key"
  else
    head -c 1024 /dev/urandom >"$w/munge/key/munge.key"
    chown munge:munge "$w/munge/key/munge.key"; chmod 0600 "$w/munge/key/munge.key"
  fi
  setpriv --reuid=munge --regid=munge --init-groups munged --foreground --socket="$w/munge/munge.sock" \
    --key-file="$w/munge/key/munge.key" --pid-file="$w/munge/munged.pid" \
    --seed-file="$w/munge/munged.seed" --log-file="$w/munge/munged.log" \
    >"$w/log/munged.out" 2>&1 &
  SLURM_PIDS+=($!)
  slurm_wait_for 10 bash -c "munge -n -S '$w/munge/munge.sock' | unmunge -S '$w/munge/munge.sock'" \
    || { slurm_say "munged did not start"; return 1; }

  # The node as slurmd sees this machine: CPUs, sockets, cores, threads,
  # RealMemory. Addresses are loopback, so CI's hostname need not resolve.
  node=$(slurmd -C | head -1)
  [[ $node == NodeName=* ]] || { slurm_say "slurmd -C said: $node"; return 1; }

  cat >"$w/etc/slurm.conf" <<CONF
ClusterName=spinoff-ci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$SLURM_PORT_BASE
SlurmdPort=$((SLURM_PORT_BASE + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$w/munge/munge.sock,cred_expire=10
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
SchedulerParameters=batch_sched_delay=0,sched_interval=1
MpiDefault=none
ReturnToService=2
MinJobAge=3600
KillWait=5
InactiveLimit=0
StateSaveLocation=$w/state
SlurmdSpoolDir=$w/spool
SlurmctldPidFile=$w/slurmctld.pid
SlurmdPidFile=$w/slurmd.pid
SlurmctldLogFile=$w/log/slurmctld.log
SlurmdLogFile=$w/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF=$w/etc/slurm.conf

  slurmctld -D -f "$SLURM_CONF" >"$w/log/slurmctld.out" 2>&1 &
  SLURM_PIDS+=($!)
  slurm_wait_for 30 scontrol ping || { slurm_say "slurmctld does not answer scontrol ping"; return 1; }
  slurmd -D -f "$SLURM_CONF" >"$w/log/slurmd.out" 2>&1 &
  SLURM_PIDS+=($!)
  # shellcheck disable=SC2016
  slurm_wait_for 60 bash -c '[[ $(sinfo -h -N -o %t | head -1) == idle ]]' \
    || { slurm_say "the node did not become idle: $(sinfo -N -l 2>&1)"; return 1; }
  slurm_say "up: $(sinfo -h -N -o '%N %c CPUs %m MB %t')"
}

slurm_stop() {
  local pid i
  for (( i=${#SLURM_PIDS[@]}-1; i>=0; i-- )); do  # slurmd, slurmctld, then munged
    pid=${SLURM_PIDS[i]}
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
  SLURM_PIDS=()
}

slurm_logs() {
  local f
  for f in "$SLURM_WORK"/log/*.log "$SLURM_WORK"/munge/munged.log "$SLURM_WORK"/log/*.out; do
    [[ -s $f ]] || continue
    # A daemon's .out repeats its .log; it matters when the .log is missing.
    [[ $f == *.out && -s ${f%.out}.log ]] && continue
    echo "----- $f (last 80 lines)"
    tail -n 80 "$f"
  done
}
