#!/usr/bin/env bash
# probe.sh [STATE_DIR] — exercise a running slurm-up.sh cluster the way a job
# executor would, printing every observation (tee it to a file).
# STATE_DIR defaults to dirname of $SLURM_CONF.  Takes ~5 minutes.
set -uo pipefail
if [ $# -ge 1 ]; then STATE_DIR=$(cd "$1" && pwd); export SLURM_CONF=$STATE_DIR/slurm.conf
else STATE_DIR=$(dirname "${SLURM_CONF:?set SLURM_CONF or pass STATE_DIR}"); fi
HERE=$(cd "$(dirname "$0")" && pwd)
W=$STATE_DIR/probe; rm -rf "$W"; mkdir -p "$W"; cd "$W"
T0=$(date +%s.%N)
ts() { awk -v a="$T0" -v b="$(date +%s.%N)" 'BEGIN{printf "%6.1f", b-a}'; }
say() { echo "[$(ts)s] $*"; }
sec() { echo; echo "=== $* ==="; }
run() { echo "\$ $*"; "$@" 2>&1 | sed 's/^/    /'; }
fields() { # job id -> the interesting scontrol fields on one line
  scontrol show job "$1" 2>&1 | grep -oE '(JobState|Reason|ExitCode|RunTime|Restarts|TimeLimit|Requeue|BatchFlag|DerivedExitCode)=[^ ]*' | tr '\n' ' '; echo; }
sq() { squeue -h -j "$1" -o '%T|%r' 2>&1 | tr '\n' ' '; echo; }
state() { scontrol show job "$1" 2>/dev/null | grep -oE 'JobState=[A-Z_]+' | cut -d= -f2; }
wait_state() { # id regex timeout_s  -> prints seconds waited
  local id=$1 re=$2 to=$3 t=$(date +%s.%N) s
  for _ in $(seq $((to * 5))); do s=$(state "$id"); [[ $s =~ ^($re)$ ]] && break; sleep 0.2; done
  say "job $id reached '$s' after $(awk -v a="$t" -v b="$(date +%s.%N)" 'BEGIN{printf "%.1f", b-a}')s (wanted $re)"; }
wait_file() { for _ in $(seq $(($2 * 10))); do [ -s "$1" ] && return 0; sleep 0.1; done; return 1; }
# script that traps signals, records them and keeps going (bash only runs
# traps between commands, hence "sleep & wait").
cat >trap.sh <<'EOF'
#!/bin/bash
log=${LOG:-trap.log}
echo "start job=$SLURM_JOB_ID restart=${SLURM_RESTART_COUNT:-unset} pid=$$ t=$(date +%s.%N)" >>"$log"
for s in TERM INT HUP USR1 USR2 CONT QUIT; do trap "echo \"got SIG$s t=\$(date +%s.%N)\" >>$log" $s; done
end=$(( $(date +%s) + ${DUR:-300} ))
while [ "$(date +%s)" -lt "$end" ]; do sleep 1 & wait $!; done
echo "normal end t=$(date +%s.%N)" >>"$log"
EOF
chmod +x trap.sh

sec "versions / config"
run sinfo --version
run scontrol show config   # trimmed below
scontrol show config | grep -E '^(MinJobAge|KillWait|OverTimeLimit|JobRequeue|ReturnToService|SlurmdTimeout|SchedulerParameters|SelectTypeParameters|ProctrackType|TaskPlugin|AccountingStorageType|JobAcctGatherType) ' >config-summary.txt
run cat config-summary.txt
run sinfo -N -o '%N %T %c %m'

sec "1. sbatch --wrap: ids, env, cwd"
mkdir -p sub && cd sub
ID=$(sbatch --parsable --job-name wrapjob --cpus-per-task 1 --mem 200M --time 1 --output "$W/wrap.out" \
  --wrap 'echo "pwd=$(pwd)"; env | grep -E "^SLURM_(JOB_ID|JOBID|CPUS_PER_TASK|CPUS_ON_NODE|RESTART_COUNT|JOB_NAME|SUBMIT_DIR|MEM_PER_NODE|NTASKS|JOB_CPUS_PER_NODE|CONF|CLUSTER_NAME|JOB_PARTITION|NODELIST)=" | sort; echo "argv0=$0"')
cd "$W"
say "sbatch --parsable printed: '$ID'"
wait_state "$ID" COMPLETED 30
run cat wrap.out
run fields "$ID"

sec "1b. sbatch with a batch script file (#SBATCH lines), --chdir"
cat >job.sh <<'EOF'
#!/bin/bash
#SBATCH --job-name=scriptjob
#SBATCH --cpus-per-task=1
#SBATCH --mem=200M
#SBATCH --time=1
echo "pwd=$(pwd) script=$0 args=$*"
echo "SLURM_JOB_ID=$SLURM_JOB_ID SLURM_CPUS_PER_TASK=${SLURM_CPUS_PER_TASK:-unset} SLURM_CPUS_ON_NODE=$SLURM_CPUS_ON_NODE SLURM_RESTART_COUNT=${SLURM_RESTART_COUNT:-unset}"
EOF
mkdir -p cwd-test
ID=$(sbatch --parsable --chdir "$W/cwd-test" --output "$W/script.out" job.sh a1 a2)
say "id $ID"; wait_state "$ID" COMPLETED 30
run cat script.out
say "default output name when --output is omitted (relative to --chdir):"
ID2=$(sbatch --parsable --chdir "$W/cwd-test" --wrap 'echo hi')
wait_state "$ID2" COMPLETED 30; run ls cwd-test

sec "2. concurrency: three 1-CPU jobs on 2 CPUs"
A=$(sbatch --parsable -J c1 -c 1 --mem 200M -t 1 -o /dev/null --wrap 'sleep 12')
B=$(sbatch --parsable -J c2 -c 1 --mem 200M -t 1 -o /dev/null --wrap 'sleep 12')
C=$(sbatch --parsable -J c3 -c 1 --mem 200M -t 1 -o /dev/null --wrap 'sleep 12')
say "submitted $A $B $C"; sleep 0.3
say "right after submit: $A: $(sq $A)"
wait_state "$B" RUNNING 20; sleep 2
for j in $A $B $C; do say "squeue $j: $(sq $j)"; done
run squeue -o '%i %j %T %r %C'
wait_state "$C" RUNNING 30
say "third job: $(fields $C)"

sec "3. COMPLETED and FAILED (exit 3) and killed by signal"
ID=$(sbatch --parsable -J ok -c 1 -t 1 -o /dev/null --wrap 'sleep 1; exit 0')
F=$(sbatch --parsable -J fail -c 1 -t 1 -o /dev/null --wrap 'sleep 1; exit 3')
K=$(sbatch --parsable -J segv -c 1 -t 1 -o /dev/null --wrap 'kill -SEGV $$')
wait_state "$ID" COMPLETED 30; wait_state "$F" FAILED 30; wait_state "$K" 'FAILED|CANCELLED|COMPLETED' 30
say "COMPLETED: $(fields $ID)"; say "FAILED:    $(fields $F)"; say "SIGSEGV:   $(fields $K)"
say "squeue on finished job: '$(sq $F)'"

sec "3b. OUT_OF_MEMORY: --mem 200M job that allocates ~1 GiB"
M=$(sbatch --parsable -J oom -c 1 --mem 200M -t 1 -o "$W/oom.out" \
  --wrap 'python3 -c "b=bytearray(1<<30); b[::4096]=b\"x\"*(len(b)//4096); print(\"allocated\", len(b)>>20, \"MiB\")" || perl -e "\$x = q(x) x (1<<30); print qq(allocated perl\n)"')
wait_state "$M" 'COMPLETED|FAILED|OUT_OF_MEMORY|CANCELLED' 60
say "OOM job: $(fields $M)"; run cat oom.out

sec "4. TIMEOUT: smallest limits (started now, checked later)"
T1=$(LOG=$W/timeout1.log DUR=300 sbatch --parsable -J to1 -c 1 -t 1 -o "$W/to1.out" trap.sh)
T0S=$(date +%s.%N)
say "submitted --time=1 job $T1: $(fields $T1)"
T2=$(sbatch --parsable -J to2 -c 1 -t 0:10 -o /dev/null --hold --wrap 'sleep 300')
say "--time=0:10 accepted? job $T2: $(scontrol show job $T2 | grep -oE 'TimeLimit=[^ ]*')"; scancel "$T2"
T3=$(sbatch --parsable -J to3 -c 1 -t 0:90 -o /dev/null --hold --wrap 'sleep 300')
say "--time=0:90 -> $(scontrol show job $T3 | grep -oE 'TimeLimit=[^ ]*')"; scancel "$T3"

sec "5. scancel of a running job: signals seen, KillWait"
X=$(LOG=$W/cancel.log sbatch --parsable -J cancel -c 1 -t 1 -o /dev/null trap.sh)
wait_state "$X" RUNNING 30; wait_file cancel.log 10; sleep 1
say "squeue while running: $(sq $X)"
say "scancel --signal=USR1 (no --full): job stays $(scancel --signal=USR1 $X; sleep 1; state $X)"
say "scancel --signal=TERM --full: job stays $(scancel --signal=TERM --full $X; sleep 1; state $X)"
say "scancel --batch --signal=USR2: $(scancel --batch --signal=USR2 $X; sleep 1; state $X)"
tc=$(date +%s.%N); say "plain scancel at t=$tc"; scancel "$X"
say "immediately after scancel: $(fields $X)"
wait_state "$X" CANCELLED 30
sleep 1
run cat cancel.log
say "CANCELLED: $(fields $X)"
say "process still alive after CANCELLED? $(pgrep -fc slurm_script) slurm_script processes"
sleep 7
run cat cancel.log
say "scancel of a PENDING (held) job:"
P=$(sbatch --parsable -J heldc -c 1 -t 1 --hold -o /dev/null --wrap true); say "held: $(sq $P) $(fields $P)"
scancel "$P"; sleep 0.5; say "after scancel: $(fields $P)"

sec "6. scontrol requeue of a running job"
R=$(LOG=$W/requeue.log DUR=300 sbatch --parsable -J rq -c 1 -t 5 -o "$W/rq.out" --open-mode=append trap.sh)
wait_state "$R" RUNNING 30; wait_file requeue.log 10; sleep 1
say "before: $(fields $R)"
run scontrol requeue "$R"
say "right after requeue: $(fields $R) squeue: $(sq $R)"
say "  times: $(scontrol show job $R | grep -oE '(EligibleTime|StartTime|SubmitTime)=[^ ]*' | tr '\n' ' ')"
for i in 1 2 3 4 5 6; do sleep 1; say "  t+${i}s: $(state $R) $(sq $R)"; done
wait_state "$R" RUNNING 200
sleep 2; say "after rerun started: $(fields $R)"
run cat requeue.log

sec "6b. scontrol requeuehold + release"
run scontrol requeuehold "$R"
say "after requeuehold: $(fields $R) squeue: $(sq $R)"
sleep 3; say "3s later: $(fields $R)"
run scontrol release "$R"
say "after release: $(fields $R)"
wait_state "$R" RUNNING 200; sleep 2
say "running again: $(fields $R)"
run cat requeue.log
say "--no-requeue job + scontrol requeue:"
NR=$(sbatch --parsable -J norq --no-requeue -c 1 -t 1 -o /dev/null --wrap 'sleep 60')
wait_state "$NR" RUNNING 60; run scontrol requeue "$NR"; say "$(fields $NR)"; scancel "$NR"
scancel "$R"; wait_state "$R" CANCELLED 30

sec "4b. TIMEOUT result"
wait_state "$T1" 'TIMEOUT|COMPLETED|FAILED|CANCELLED' 150
say "TIMEOUT job ended $(awk -v a="$T0S" -v b="$(date +%s.%N)" 'BEGIN{printf "%.1f", b-a}')s after submit: $(fields $T1)"
run cat timeout1.log
run cat to1.out

sec "7. slurmctld restart with a running job"
S=$(LOG=$W/restart.log DUR=60 sbatch --parsable -J survive -c 1 -t 5 -o /dev/null trap.sh)
wait_state "$S" RUNNING 30; sleep 1
CPID=$(cat "$STATE_DIR/run/slurmctld.pid")
say "stopping slurmctld $CPID (TERM)"; kill -TERM "$CPID"; while kill -0 "$CPID" 2>/dev/null; do sleep 0.1; done
say "squeue with controller down:"; run timeout 20 squeue -h -j "$S"
say "job still running on node? $(pgrep -fa slurm_script | tr '\n' ';')"
sleep 3
say "restarting via slurm-up.sh"; "$HERE/slurm-up.sh" "$STATE_DIR" 2>&1 | sed 's/^/    /'
say "after restart: $(fields $S) squeue: $(sq $S)"
run cat restart.log
say "finished jobs still known after restart? job $ID: $(fields $ID)"
scancel "$S"; wait_state "$S" CANCELLED 30

sec "8. sacct without accounting; unknown ids"
run sacct -j "$ID"
run sacct -j "$ID" -X -n -P -o JobID,State,ExitCode
run scontrol show job 999999; echo "    rc=$(scontrol show job 999999 >/dev/null 2>&1; echo $?)"
run squeue -h -j 999999 -o '%T|%r'; echo "    rc=$(squeue -h -j 999999 >/dev/null 2>&1; echo $?)"
run scancel 999999; echo "    rc=$(scancel 999999 >/dev/null 2>&1; echo $?)"
run scontrol requeue 999999

sec "9. NODE_FAIL: kill -9 slurmd while jobs run"
N1=$(sbatch --parsable -J nf-norq --no-requeue -c 1 -t 5 -o /dev/null --wrap 'sleep 300')
N2=$(sbatch --parsable -J nf-rq -c 1 -t 5 -o /dev/null --wrap 'sleep 300')
wait_state "$N2" RUNNING 30; wait_state "$N1" RUNNING 30
DPID=$(cat "$STATE_DIR/run/slurmd.pid"); kill -KILL "$DPID"; tk=$(date +%s)
say "killed slurmd $DPID"
for _ in $(seq 60); do
  ns=$(sinfo -h -N -o '%T'); s1=$(state $N1)
  [ "$s1" != RUNNING ] && break; sleep 2
done
say "$(( $(date +%s) - tk ))s later: node=$ns; N1: $(fields $N1)"
say "N2 (requeueable): $(fields $N2)"
run sinfo -R
say "orphaned job processes (sleep 300) still alive: $(pgrep -fc 'sleep 300')"
say "restarting slurmd via slurm-up.sh"; "$HERE/slurm-up.sh" "$STATE_DIR" 2>&1 | sed 's/^/    /'
sleep 3
say "after slurmd restart: N1: $(fields $N1)"; say "N2: $(fields $N2)"
say "orphaned sleep 300 still alive: $(pgrep -fc 'sleep 300')"
for _ in $(seq 30); do [ "$(state $N2)" = RUNNING ] && break; sleep 1; done
say "N2 later: $(fields $N2)"
scancel "$N2" 2>/dev/null; sleep 2

sec "10. MinJobAge: first job still listed at end"
say "$(fields $(head -1 <<<"$ID"))"
run squeue -a -t all -o '%i %j %T %r'
say "probe done in $(ts)s"
