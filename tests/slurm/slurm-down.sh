#!/usr/bin/env bash
# slurm-down.sh STATE_DIR — stop the cluster started by slurm-up.sh STATE_DIR:
# slurmd, slurmctld, munged by their recorded pids (TERM, then KILL after a
# bound), then sweep any slurmstepd / job process left in the private cgroup.
set -uo pipefail
STATE_DIR=${1:?usage: slurm-down.sh STATE_DIR}
[ -d "$STATE_DIR" ] || { echo "[slurm-down] no $STATE_DIR" >&2; exit 0; }
STATE_DIR=$(cd "$STATE_DIR" && pwd)
BOUND=${TAIT_SLURM_KILL_BOUND:-10}   # seconds between TERM and KILL
log() { echo "[slurm-down] $*" >&2; }

stop_pid() {  # name pid
  local name=$1 pid=$2
  kill -0 "$pid" 2>/dev/null || return 0
  kill -TERM "$pid" 2>/dev/null
  for _ in $(seq $((BOUND * 10))); do kill -0 "$pid" 2>/dev/null || { log "$name ($pid) stopped"; return 0; }; sleep 0.1; done
  log "$name ($pid) ignored TERM for ${BOUND}s: KILL"
  kill -KILL "$pid" 2>/dev/null
  for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
}

# slurmd first (so it stops launching), then the controller, then munge.
for name in slurmd slurmctld munged; do
  f=$STATE_DIR/run/$name.pid
  [ -s "$f" ] && stop_pid "$name" "$(cat "$f")"
  rm -f "$f"
done

# Stragglers: slurmstepd and job processes are not children of slurmd after
# it forks them, so they are found through the cgroup slurm-up.sh put every
# daemon into (all descendants inherit it).
CGF=$STATE_DIR/run/cgroup
if [ -s "$CGF" ]; then
  CG=$(cat "$CGF")
  if [ -d "$CG" ]; then
    all=
    for sig in TERM KILL; do
      pids=$(cat "$CG/cgroup.procs" 2>/dev/null)
      [ -z "$pids" ] && break
      all="$all $pids"
      log "sending $sig to leftover: $(echo $pids)"
      kill -"$sig" $pids 2>/dev/null
      for _ in $(seq $((BOUND * 10))); do [ -z "$(cat "$CG/cgroup.procs" 2>/dev/null)" ] && break; sleep 0.1; done
    done
    # killed processes linger as zombies until init reaps them: wait (bounded)
    for _ in $(seq 50); do
      left=; for p in $all; do [ -e /proc/$p ] && left="$left $p"; done
      [ -z "$left" ] && break; sleep 0.1
    done
    [ -n "${left:-}" ] && log "still present (zombies?):$left"
    rmdir "$CG" 2>/dev/null || log "could not remove $CG"
  fi
  rm -f "$CGF"
fi
rm -f "$STATE_DIR/munge/munge.socket" "$STATE_DIR/munge/munge.socket.lock"
log "down"
