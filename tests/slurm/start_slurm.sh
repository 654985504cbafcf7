# A real single-node Slurm on localhost for the tests (docs/SCALE.md "Slurm"), started from a
# temporary folder and gone when the test is: source this file, then
#
#   slurm_start            # munged + slurmctld + slurmd, waits until `sinfo` shows the node idle
#   sbatch --array=0-2 ... # SLURM_CONF points at the generated slurm.conf
#   slurm_wait_jobs 300 J1 J2   # waits until the jobs have ended; fails unless every task COMPLETED
#
# Everything lives in $SLURM_TEST_DIR (mktemp): the generated munge key, slurm.conf, state, spool,
# logs and sockets. No file outside it is read or written (the Debian packages' /etc/munge and
# /etc/slurm are not used), the ports are free ones chosen at start, so a Slurm already running on
# the machine is not disturbed. Every command that could hang runs under `timeout`.
# On exit (trap), and also when the test's shell is killed (a guard process watches it), the
# jobs are cancelled, the daemons stopped and the folder removed.
#
# When the packages are missing (Debian's slurm-wlm, munge), slurm_start prints
# "LIPBENCH_TEST_SKIPPED: <why>" and exits 77, which tests/CMakeLists.txt declares as the test's
# SKIP_RETURN_CODE: ctest reports the test as skipped, never as passed.
# Set SLURM_TEST_KEEP=1 to keep the folder (the logs) after the test.

SLURM_TEST_SKIP=77

slurm_skip() {
  echo "LIPBENCH_TEST_SKIPPED: $*"
  exit "$SLURM_TEST_SKIP"
}

slurm_log() { echo "start_slurm: $*" >&2; }

# The logs of the daemons, printed when something fails.
slurm_dump_logs() {
  local f
  for f in "$SLURM_TEST_DIR"/log/*; do
    [[ -f $f ]] || continue
    echo "---- $f (last 30 lines)" >&2
    tail -n 30 "$f" >&2
  done
}

slurm_fail() {
  echo "start_slurm: FAILED: $*" >&2
  slurm_dump_logs
  exit 1
}

# A TCP port no one listens on now (the kernel's choice for port 0).
slurm_free_port() {
  /usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

slurm_stop() {
  [[ -n ${SLURM_TEST_DIR:-} && -d $SLURM_TEST_DIR ]] || return 0
  local d=$SLURM_TEST_DIR pid f
  if [[ -f $d/slurm.conf ]]; then
    SLURM_CONF=$d/slurm.conf timeout 10 scancel --quiet --partition=lipbench >/dev/null 2>&1 || true
  fi
  # The daemons, by the pid files this file's daemons wrote: TERM to all three at once (the test
  # cluster's state is thrown away, so `scontrol shutdown`'s orderly save, 4-5 s, and waiting for
  # munged, which it does not stop, are not needed), then up to 10 s each before KILL.
  local pids=()
  for f in "$d"/run/slurmctld.pid "$d"/run/slurmd.pid "$d"/run/munged.pid; do
    [[ -f $f ]] || continue
    pid=$(cat "$f" 2>/dev/null) || continue
    [[ $pid =~ ^[0-9]+$ ]] || continue
    kill -TERM "$pid" 2>/dev/null
    pids+=("$pid")
  done
  for pid in "${pids[@]}"; do
    for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null
  done
  [[ -n ${SLURM_GUARD_PID:-} ]] && kill "$SLURM_GUARD_PID" 2>/dev/null
  if [[ ${SLURM_TEST_KEEP:-0} == 1 ]]; then
    slurm_log "kept $d"
  else
    rm -rf "$d"
  fi
  SLURM_TEST_DIR=
}

slurm_start() {
  local tool
  for tool in munged munge slurmctld slurmd sbatch squeue sinfo scontrol scancel; do
    command -v "$tool" >/dev/null 2>&1 ||
      slurm_skip "$tool is not installed (Debian packages slurm-wlm and munge; ./run.sh test installs them)"
  done
  SLURM_TEST_DIR=$(mktemp -d "${TMPDIR:-/tmp}/lipbench-slurm.XXXXXX")
  trap slurm_stop EXIT
  trap 'exit 130' INT TERM
  local d=$SLURM_TEST_DIR
  mkdir -p "$d"/etc "$d"/run "$d"/log "$d"/state "$d"/spool "$d"/jobs
  # munged refuses a socket folder that others cannot traverse, and a key readable by others.
  chmod 755 "$d" "$d"/run
  chmod 700 "$d"/etc
  head -c 1024 /dev/urandom >"$d"/etc/munge.key
  chmod 400 "$d"/etc/munge.key

  # The guard: when the test's shell dies without running its trap (ctest's timeout kills it),
  # this process stops the daemons and removes the folder.
  local parent=$$
  (
    trap '' INT
    while kill -0 "$parent" 2>/dev/null && [[ -d $d ]]; do sleep 2; done
    [[ -d $d ]] && SLURM_TEST_DIR=$d SLURM_GUARD_PID= slurm_stop
  ) </dev/null >/dev/null 2>&1 &
  SLURM_GUARD_PID=$!

  timeout 20 munged --key-file="$d"/etc/munge.key --socket="$d"/run/munge.socket --pid-file="$d"/run/munged.pid \
    --log-file="$d"/log/munged.log --seed-file="$d"/run/munged.seed </dev/null >"$d"/log/munged.out 2>&1 ||
    slurm_fail "munged did not start"
  timeout 10 munge -n -S "$d"/run/munge.socket | timeout 10 unmunge -S "$d"/run/munge.socket >/dev/null ||
    slurm_fail "munge cannot encode and decode a credential"

  # The node as slurmd sees it (CPUs, sockets, cores, memory): a node configured with more than
  # the machine has is drained.
  local hw
  hw=$(timeout 20 slurmd -C | head -n 1 | sed -e 's/^NodeName=[^ ]* //') || slurm_fail "slurmd -C failed"
  [[ $hw == *CPUs=* ]] || slurm_fail "slurmd -C printed no CPUs: $hw"
  local user ctld_port slurmd_port
  user=$(id -un)
  ctld_port=$(slurm_free_port) || slurm_fail "no free port"
  slurmd_port=$(slurm_free_port) || slurm_fail "no free port"
  [[ $ctld_port != "$slurmd_port" ]] || slurmd_port=$(slurm_free_port)
  cat >"$d"/slurm.conf <<EOF
# lipbench's test Slurm (tests/slurm/start_slurm.sh): one node, this machine
ClusterName=lipbench
SlurmctldHost=localhost
SlurmUser=$user
SlurmdUser=$user
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$d/run/munge.socket
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/run/slurmctld.pid
SlurmdPidFile=$d/run/slurmd.pid
SlurmctldLogFile=$d/log/slurmctld.log
SlurmdLogFile=$d/log/slurmd.log
# No cgroups: processes are tracked through /proc, tasks are not bound or confined.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
PlugStackConfig=$d/etc/plugstack.conf
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MinJobAge=600
SlurmctldTimeout=30
SlurmdTimeout=30
SlurmctldDebug=info
SlurmdDebug=info
NodeName=localhost NodeAddr=127.0.0.1 $hw State=UNKNOWN
PartitionName=lipbench Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
  : >"$d"/etc/plugstack.conf
  export SLURM_CONF=$d/slurm.conf
  # Jobs must not inherit a Slurm job's settings when the test itself runs inside one.
  unset SLURM_JOB_ID SLURM_JOBID SLURM_ARRAY_TASK_ID SLURM_ARRAY_TASK_COUNT SLURM_ARRAY_TASK_MIN SLURM_ARRAY_TASK_MAX \
    SLURM_ARRAY_TASK_STEP SLURM_ARRAY_JOB_ID

  # (their standard streams go to files: ctest waits for every holder of its output pipe)
  timeout 30 slurmctld -f "$SLURM_CONF" </dev/null >"$d"/log/slurmctld.out 2>&1 || slurm_fail "slurmctld did not start"
  timeout 30 slurmd -f "$SLURM_CONF" -N localhost </dev/null >"$d"/log/slurmd.out 2>&1 || slurm_fail "slurmd did not start"
  local state="" i
  for i in $(seq 1 60); do
    state=$(timeout 10 sinfo -h -n localhost -o %T 2>/dev/null) || state=""
    [[ $state == idle ]] && break
    sleep 1
  done
  [[ $state == idle ]] || slurm_fail "the node is not idle after 60 s (sinfo says '${state:-nothing}')"
  slurm_log "Slurm $(sinfo -V | awk '{print $2}') up in $d (node localhost: $hw; ports $ctld_port/$slurmd_port)"
}

# slurm_wait_jobs TIMEOUT_S JOBID...: waits until none of the jobs (array jobs included) is pending
# or running, then requires every task to have COMPLETED with exit code 0; fails naming the task,
# its state and its output file otherwise, and when TIMEOUT_S pass first.
slurm_wait_jobs() {
  local limit=$1
  shift
  local ids
  ids=$(IFS=,; echo "$*")
  local start=$SECONDS
  while timeout 10 squeue -h -j "$ids" -o %i 2>/dev/null | grep -q .; do
    ((SECONDS - start < limit)) || { timeout 10 squeue -j "$ids" >&2; slurm_fail "jobs $ids still queued after $limit s"; }
    sleep 1
  done
  local bad=0 line id
  for id in "$@"; do
    # one line per task of an array (scontrol keeps ended jobs for MinJobAge seconds)
    while read -r line; do
      [[ -n $line ]] || continue
      local job state code out
      job=$(sed -n 's/.*JobId=\([0-9]*\).*/\1/p' <<<"$line")
      state=$(sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' <<<"$line")
      code=$(sed -n 's/.* ExitCode=\([0-9:]*\).*/\1/p' <<<"$line")
      out=$(sed -n 's/.* StdOut=\([^ ]*\).*/\1/p' <<<"$line")
      if [[ $state != COMPLETED || $code != 0:0 ]]; then
        echo "start_slurm: job $job: $state, exit code $code; its output $out:" >&2
        [[ -f $out ]] && tail -n 20 "$out" >&2
        bad=1
      fi
    done < <(timeout 10 scontrol -o show job "$id")
  done
  ((bad == 0)) || slurm_fail "jobs $ids did not all complete"
}
