#!/usr/bin/env bash
# A single-node Slurm cluster on localhost for the farm tests (tests/python/test_farm.py):
#   slurm-cluster.sh start DIR   munged, slurmctld and slurmd with their key, config, state and
#                                logs under DIR, the node sized from `slurmd -C` (this machine's
#                                real CPUs and memory); prints `export SLURM_CONF=...`
#   slurm-cluster.sh stop DIR    stops them
# Needs root (slurmd starts jobs as their users) and Debian's slurm-wlm and munge
# (scripts/setup-test-env.sh installs them). Ports 16817/16818 unless SLURM_TEST_PORT is set.
set -euo pipefail

cmd="${1:?usage: slurm-cluster.sh start|stop DIR}"
dir="$(mkdir -p "${2:?usage: slurm-cluster.sh start|stop DIR}" && cd "$2" && pwd)"
port="${SLURM_TEST_PORT:-16817}"

stop() {
    for pidfile in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
        if [[ -f "$pidfile" ]]; then
            kill "$(cat "$pidfile")" 2>/dev/null || true
        fi
    done
    for _ in $(seq 50); do
        alive=0
        for pidfile in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"; do
            if [[ -f "$pidfile" ]] && kill -0 "$(cat "$pidfile")" 2>/dev/null; then alive=1; fi
        done
        [[ $alive == 0 ]] && break
        sleep 0.1
    done
    rm -f "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge/munged.pid"
}

case "$cmd" in
stop)
    stop
    exit 0
    ;;
start) ;;
*)
    echo "slurm-cluster.sh: unknown command $cmd (start or stop)" >&2
    exit 2
    ;;
esac

if [[ "$(id -u)" != 0 ]]; then
    echo "slurm-cluster.sh: needs root (slurmd runs jobs as their users)" >&2
    exit 1
fi
for tool in munged slurmctld slurmd sbatch; do
    command -v "$tool" >/dev/null || {
        echo "slurm-cluster.sh: $tool not found (apt-get install slurm-wlm munge)" >&2
        exit 1
    }
done

stop
mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log"
chmod 700 "$dir/munge"
if [[ ! -f "$dir/munge/munge.key" ]]; then
    head -c 1024 /dev/urandom >"$dir/munge/munge.key"
    chmod 600 "$dir/munge/munge.key"
fi
munged --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
    --seed-file="$dir/munge/munge.seed" --force

# The node as slurmd sees this machine, less 512 MiB for the daemons.
read -r cpus memory < <(slurmd -C | awk '
    /^NodeName/ { for (i = 1; i <= NF; i++) { split($i, kv, "="); v[kv[1]] = kv[2] } }
    END { print v["CPUs"], v["RealMemory"] - 512 }')
host="$(hostname)"
cat >"$dir/slurm.conf" <<EOF
ClusterName=omgtest
SlurmctldHost=$host
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool/%n
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
MailProg=/bin/true
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
SchedulerParameters=defer_batch
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MinJobAge=600
NodeName=$host CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$dir/slurm.conf"
slurmctld -f "$dir/slurm.conf" -c
slurmd -f "$dir/slurm.conf" -N "$host"
for _ in $(seq 100); do
    if sinfo -h -o %T 2>/dev/null | grep -qx idle; then
        echo "export SLURM_CONF=$dir/slurm.conf"
        exit 0
    fi
    sleep 0.2
done
echo "slurm-cluster.sh: the node did not come up in 20 s; logs in $dir/log" >&2
tail -n 20 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
stop
exit 1
