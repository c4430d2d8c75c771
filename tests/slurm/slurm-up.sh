#!/usr/bin/env bash
# slurm-up.sh STATE_DIR — start a private one-node Slurm cluster (munged +
# slurmctld + slurmd) whose every file lives under STATE_DIR.  Idempotent:
# running it again while the cluster is up only re-checks and re-prints.
#
# Env knobs: TAIT_SLURM_CTLD_PORT (default 6817), TAIT_SLURM_SLURMD_PORT
# (default 6818), TAIT_SLURM_WAIT (seconds to wait for node idle, default 60),
# TAIT_SLURM_CRED_EXPIRE (default 10), TAIT_SLURM_EXTRA_CONF (lines appended
# to slurm.conf; later lines win), TAIT_SLURM_CGROUP=1 (cgroup v1 mode:
# proctrack/task cgroup, memory enforced, over-limit jobs end OUT_OF_MEMORY).
set -euo pipefail

STATE_DIR=${1:?usage: slurm-up.sh STATE_DIR}
mkdir -p "$STATE_DIR"
STATE_DIR=$(cd "$STATE_DIR" && pwd)
CTLD_PORT=${TAIT_SLURM_CTLD_PORT:-6817}
SLURMD_PORT=${TAIT_SLURM_SLURMD_PORT:-6818}
WAIT=${TAIT_SLURM_WAIT:-60}
T0=$(date +%s.%N)
log() { echo "[slurm-up] $*" >&2; }
elapsed() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN{printf "%.1f", b-a}'; }

# ---------------------------------------------------------------- install
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
   || ! command -v munged >/dev/null || ! command -v sinfo >/dev/null; then
  log "installing slurm-wlm + munge with apt-get"
  TI=$(date +%s.%N)
  export DEBIAN_FRONTEND=noninteractive
  # Make sure the packages' maintainer scripts do not start system-wide
  # services (munge/slurmd/slurmctld) that would clash with ours.
  PRC_CREATED=
  if [ ! -e /usr/sbin/policy-rc.d ]; then
    printf '#!/bin/sh\nexit 101\n' >/usr/sbin/policy-rc.d
    chmod 755 /usr/sbin/policy-rc.d
    PRC_CREATED=1
  fi
  apt-get -o DPkg::Lock::Timeout=600 update -qq
  apt-get install -y -qq --no-install-recommends -o DPkg::Lock::Timeout=600 \
    -o Dpkg::Options::=--force-confdef -o Dpkg::Options::=--force-confold \
    slurm-wlm munge >"$STATE_DIR/apt-install.log" 2>&1 \
    || { tail -30 "$STATE_DIR/apt-install.log" >&2; exit 1; }
  [ -n "$PRC_CREATED" ] && rm -f /usr/sbin/policy-rc.d
  log "install took $(elapsed "$TI") s"
  echo "$(elapsed "$TI")" >"$STATE_DIR/install-seconds"
fi

mkdir -p "$STATE_DIR"/{munge,spool/slurmd,state,log,run}
chmod 755 "$STATE_DIR/munge"   # socket reachable by non-root clients; key stays 0600
CONF=$STATE_DIR/slurm.conf
MUNGE_SOCK=$STATE_DIR/munge/munge.socket
export SLURM_CONF=$CONF

alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

# A cgroup (v1 "pids" controller, if writable) that every daemon and
# therefore every slurmstepd and job process is born into, so that
# slurm-down.sh can sweep up stragglers that escaped the recorded pids.
CG=
if [ -d /sys/fs/cgroup/pids ] && [ -w /sys/fs/cgroup/pids ]; then
  CG=/sys/fs/cgroup/pids/tait-slurm-$(echo "$STATE_DIR" | md5sum | cut -c1-12)
  mkdir -p "$CG" 2>/dev/null || CG=
fi
[ -n "$CG" ] && echo "$CG" >"$STATE_DIR/run/cgroup"
# run_in_cg CMD...: start CMD (detached, new session) inside $CG; echo pid.
run_in_cg() {
  local out=$1; shift
  ( [ -n "$CG" ] && echo $BASHPID >"$CG/cgroup.procs"
    exec setsid "$@" </dev/null >>"$out" 2>&1 ) &
  echo $!
}

# ---------------------------------------------------------------- munge
if [ ! -s "$STATE_DIR/munge/munge.key" ]; then
  log "creating munge key"
  if command -v mungekey >/dev/null; then
    mungekey --create --keyfile="$STATE_DIR/munge/munge.key" --force
  else
    dd if=/dev/urandom bs=1 count=1024 of="$STATE_DIR/munge/munge.key" 2>/dev/null
  fi
  chmod 600 "$STATE_DIR/munge/munge.key"
fi
if ! alive "$STATE_DIR/run/munged.pid"; then
  rm -f "$MUNGE_SOCK" "$MUNGE_SOCK.lock"
  # -F: foreground (so $! is the daemon); --force: run as root / tolerate
  # our directory permissions.  Socket, pid, log, seed and key are all private.
  pid=$(run_in_cg "$STATE_DIR/log/munged.out" munged -F --force \
        --socket="$MUNGE_SOCK" \
        --key-file="$STATE_DIR/munge/munge.key" \
        --pid-file="$STATE_DIR/munge/munged.pid" \
        --log-file="$STATE_DIR/log/munged.log" \
        --seed-file="$STATE_DIR/munge/munged.seed")
  echo "$pid" >"$STATE_DIR/run/munged.pid"
  for _ in $(seq 50); do [ -S "$MUNGE_SOCK" ] && break; sleep 0.1; done
  [ -S "$MUNGE_SOCK" ] || { log "munged did not come up"; cat "$STATE_DIR/log/munged"* >&2; exit 1; }
fi
munge -S "$MUNGE_SOCK" -n | unmunge -S "$MUNGE_SOCK" >/dev/null \
  || { log "munge round-trip failed"; exit 1; }

# ---------------------------------------------------------------- slurm.conf
# A conf copied in with the state dir (a clone whose target/ was copied from
# another) names the other dir's munge socket and spool: regenerate it.
if [ -s "$CONF" ] && ! grep -qxF "StateSaveLocation=$STATE_DIR/state" "$CONF"; then
  log "$CONF names another state dir; regenerating it (and forgetting that dir's daemon pids)"
  rm -f "$CONF" "$STATE_DIR"/run/*.pid
fi
if [ ! -s "$CONF" ]; then
  HOST=$(hostname -s)
  # "NodeName=vm CPUs=2 Boards=1 SocketsPerBoard=... RealMemory=..." (first line)
  NODELINE=$(slurmd -C | head -1)
  cat >"$CONF" <<EOF
# generated by slurm-up.sh — private one-node test cluster
ClusterName=tait-test
SlurmctldHost=$HOST
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire (default 120 s) is also how long a requeued job must wait
# before it may start again (Reason=BeginTime); 10 s keeps requeue tests fast.
AuthInfo=socket=$MUNGE_SOCK,cred_expire=${TAIT_SLURM_CRED_EXPIRE:-10}

StateSaveLocation=$STATE_DIR/state
SlurmdSpoolDir=$STATE_DIR/spool/slurmd
SlurmctldPidFile=$STATE_DIR/run/slurmctld.pidfile
SlurmdPidFile=$STATE_DIR/run/slurmd.pidfile
SlurmctldLogFile=$STATE_DIR/log/slurmctld.log
SlurmdLogFile=$STATE_DIR/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info

# no cgroups: plain process tracking, no task binding
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
# no accounting at all
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MailProg=/bin/true

SchedulerType=sched/backfill
SchedulerParameters=sched_min_interval=0,bf_interval=5
SelectType=select/cons_tres
# CR_Core: cores are the consumable; --mem is checked against RealMemory but not
# consumed (with CR_Core_Memory a job without --mem gets the whole node memory
# (DefMemPerNode=UNLIMITED) and blocks every other job).
SelectTypeParameters=CR_Core

# finished jobs stay in 'scontrol show job' for 10 minutes
MinJobAge=600
ReturnToService=2
KillWait=5
OverTimeLimit=0
InactiveLimit=0
SlurmdTimeout=30
MessageTimeout=10

$NODELINE State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
  if [ "${TAIT_SLURM_CGROUP:-0}" = 1 ]; then
    # Optional cgroup-v1 mode (works on this hybrid-cgroup VM): real memory
    # limits, so an over-limit job ends OUT_OF_MEMORY.  Memory becomes a
    # consumable, so jobs without --mem get DefMemPerCPU.
    cat >"$STATE_DIR/cgroup.conf" <<EOC
CgroupPlugin=cgroup/v1
CgroupMountpoint=/sys/fs/cgroup
CgroupAutomount=no
ConstrainCores=no
ConstrainRAMSpace=yes
ConstrainSwapSpace=no
EOC
    printf '%s\n' '# TAIT_SLURM_CGROUP=1 overrides' ProctrackType=proctrack/cgroup \
      TaskPlugin=task/cgroup SelectTypeParameters=CR_Core_Memory DefMemPerCPU=1000 >>"$CONF"
  fi
  # extra/overriding lines for experiments (later lines win)
  [ -n "${TAIT_SLURM_EXTRA_CONF:-}" ] && printf '%s\n' "$TAIT_SLURM_EXTRA_CONF" >>"$CONF"
  log "wrote $CONF"
fi

# ---------------------------------------------------------------- daemons
if ! alive "$STATE_DIR/run/slurmctld.pid"; then
  pid=$(run_in_cg "$STATE_DIR/log/slurmctld.out" slurmctld -D -f "$CONF")
  echo "$pid" >"$STATE_DIR/run/slurmctld.pid"
  log "slurmctld pid $pid"
fi
# Waits are bounded by a deadline, not by a count of tries: one `scontrol` or
# `sinfo` call can block for MessageTimeout (10 s) while slurmctld is
# unreachable, so each call is also cut off by `timeout`.
DEADLINE=$(( $(date +%s) + WAIT ))
until timeout 5 scontrol ping >/dev/null 2>&1; do
  [ "$(date +%s)" -lt "$DEADLINE" ] || { log "slurmctld did not answer within ${WAIT}s"; tail -20 "$STATE_DIR/log/slurmctld"* >&2; exit 1; }
  sleep 0.2
done
if ! alive "$STATE_DIR/run/slurmd.pid"; then
  pid=$(run_in_cg "$STATE_DIR/log/slurmd.out" slurmd -D -f "$CONF")
  echo "$pid" >"$STATE_DIR/run/slurmd.pid"
  log "slurmd pid $pid"
fi

# ---------------------------------------------------------------- wait idle
NODE=$(awk '/^NodeName=/{sub("NodeName=","",$1); print $1; exit}' "$CONF")
state=
DEADLINE=$(( $(date +%s) + WAIT ))
while [ "$(date +%s)" -lt "$DEADLINE" ]; do
  state=$(timeout 5 sinfo -h -N -n "$NODE" -o '%T' 2>/dev/null || true)
  case "$state" in
    idle|mixed|allocated) break ;;
    drain*|down*)
      # left over from an earlier run with the same state dir
      scontrol update nodename="$NODE" state=resume >/dev/null 2>&1 || true ;;
  esac
  for f in munged slurmctld slurmd; do
    alive "$STATE_DIR/run/$f.pid" || { log "$f died"; tail -20 "$STATE_DIR/log/$f"* >&2; exit 1; }
  done
  sleep 0.2
done
case "$state" in
  idle|mixed|allocated) ;;
  *) log "node $NODE not idle after ${WAIT}s (state '$state')"; sinfo -R >&2 || true; exit 1 ;;
esac
log "node $NODE is $state; up in $(elapsed "$T0") s"
echo "export SLURM_CONF=$CONF"
