#!/usr/bin/env bash
# A one-node Slurm cluster in a folder, for tests: munged, slurmctld and slurmd on this host,
# as the current user, with a generated slurm.conf; nothing outside the folder is touched.
#   source tests/slurm/slurm_cluster.sh; slurm_start DIR; ...; slurm_stop
# Needs Debian's munge, slurmctld, slurmd and slurm-client; slurm_available says whether they are.
slurm_available() {
  local c
  for c in munged mungekey slurmctld slurmd sbatch squeue scancel sinfo; do
    command -v "$c" >/dev/null 2>&1 || [ -x "/usr/sbin/$c" ] || return 1
  done
}

slurm_start() {
  SLURM_DIR="$(realpath -m "$1")"
  mkdir -p "$SLURM_DIR"/{munge,state,spool,log}
  chmod 700 "$SLURM_DIR/munge"
  export PATH="$PATH:/usr/sbin"
  mungekey --create --keyfile "$SLURM_DIR/munge/munge.key" --force >/dev/null 2>&1 ||
    { echo "slurm_cluster: mungekey failed" >&2; return 1; }
  chmod 600 "$SLURM_DIR/munge/munge.key"
  munged --force --socket="$SLURM_DIR/munge/socket" --key-file="$SLURM_DIR/munge/munge.key" \
    --log-file="$SLURM_DIR/log/munged.log" --pid-file="$SLURM_DIR/munge/munged.pid" \
    --seed-file="$SLURM_DIR/munge/seed" || { echo "slurm_cluster: munged failed:" >&2; cat "$SLURM_DIR/log/munged.log" >&2; return 1; }
  local user host port cpus mem
  user="$(id -un)"
  host="$(hostname -s)"
  cpus="$(nproc)"
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
  port=$(( 20000 + ($$ % 10000) * 2 ))
  cat > "$SLURM_DIR/slurm.conf" <<CONF
ClusterName=treerecon-test
SlurmctldHost=$host
SlurmUser=$user
SlurmdUser=$user
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$SLURM_DIR/munge/socket
CredType=cred/munge
StateSaveLocation=$SLURM_DIR/state
SlurmdSpoolDir=$SLURM_DIR/spool
SlurmctldPidFile=$SLURM_DIR/slurmctld.pid
SlurmdPidFile=$SLURM_DIR/slurmd.pid
SlurmctldLogFile=$SLURM_DIR/log/slurmctld.log
SlurmdLogFile=$SLURM_DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MaxArraySize=1001
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONF
  export SLURM_CONF="$SLURM_DIR/slurm.conf"
  slurmctld -f "$SLURM_CONF" -i || { echo "slurm_cluster: slurmctld failed" >&2; cat "$SLURM_DIR/log/slurmctld.log" >&2; return 1; }
  slurmd -f "$SLURM_CONF" -N "$host" || { echo "slurm_cluster: slurmd failed" >&2; cat "$SLURM_DIR/log/slurmd.log" >&2; return 1; }
  local i
  for i in $(seq 1 100); do
    if sinfo -h -o '%t' 2>/dev/null | grep -Eq '^(idle|mix|alloc)'; then return 0; fi
    sleep 0.3
  done
  echo "slurm_cluster: the node did not come up" >&2
  sinfo >&2 || true
  tail -20 "$SLURM_DIR/log/slurmctld.log" "$SLURM_DIR/log/slurmd.log" >&2 || true
  return 1
}

slurm_stop() {
  [ -n "${SLURM_DIR:-}" ] || return 0
  local f
  for f in slurmd.pid slurmctld.pid munge/munged.pid; do
    [ -f "$SLURM_DIR/$f" ] && kill "$(cat "$SLURM_DIR/$f")" 2>/dev/null || true
  done
  sleep 0.5
  for f in slurmd.pid slurmctld.pid munge/munged.pid; do
    [ -f "$SLURM_DIR/$f" ] && kill -9 "$(cat "$SLURM_DIR/$f")" 2>/dev/null || true
  done
  return 0
}
