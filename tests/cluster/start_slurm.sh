#!/usr/bin/env bash
# Install and start a single-node SLURM on this machine (slurmctld + slurmd on localhost), for
# tests/cluster/test_slurm.py. Needs root and a reachable Debian package registry; no systemd.
#   tests/cluster/start_slurm.sh          install if needed, (re)write the config, start, wait until idle
#   tests/cluster/start_slurm.sh --stop   stop the daemons it started
# Exit status 3: the packages could not be installed (no registry); any other failure is 1.
# The node is this machine: all its cores (nproc) and its memory less 1 GiB. Jobs are scheduled by
# core and memory (select/cons_tres, CR_Core_Memory), and jobacct_gather/linux polls every job each
# second and kills one that uses more memory than it asked for (OverMemoryKill), so a profile whose
# mem_mb is too small fails here as it would on a real cluster. There is no slurmdbd (that needs a
# MySQL/MariaDB): accounting storage is none and `sacct` answers from slurmctld for jobs younger than
# MinJobAge (1 h here); every finished job is also one line of /var/log/slurm/jobcomp.log
# (jobcomp/filetxt), which the test reads to see that its jobs went through SLURM.
set -euo pipefail

CONF_DIR=/etc/slurm
LOG_DIR=/var/log/slurm
STATE_DIR=/var/lib/slurm
RUN_DIR=/run/slurm

stop() {
    for pidfile in "$RUN_DIR/slurmd.pid" "$RUN_DIR/slurmctld.pid"; do
        if [[ -s $pidfile ]] && kill -0 "$(cat "$pidfile")" 2>/dev/null; then
            kill "$(cat "$pidfile")"
        fi
    done
}

if [[ ${1:-} == --stop ]]; then
    stop
    exit 0
fi

if [[ $(id -u) != 0 ]]; then
    echo "start_slurm.sh: needs root (it installs packages and starts daemons)" >&2
    exit 1
fi

t0=$(date +%s.%N)
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    if ! { timeout 300 apt-get update -qq && timeout 600 apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null; }; then
        echo "start_slurm.sh: could not install slurm-wlm and munge with apt-get (is the Debian package registry reachable?)" >&2
        exit 3  # .ci/run: the cluster test is skipped, not failed
    fi
fi
t1=$(date +%s.%N)

# munge: the package made a key; the daemon runs as root here (no systemd to start it as munge).
install -d -m 0700 -o munge -g munge /etc/munge /var/lib/munge /var/log/munge
install -d -m 0755 -o munge -g munge /run/munge
[[ -s /etc/munge/munge.key ]] || mungekey --create --keyfile=/etc/munge/munge.key
chown munge:munge /etc/munge/munge.key && chmod 0400 /etc/munge/munge.key
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    runuser -u munge -- /usr/sbin/munged
    for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.1; done
fi

host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 - 1024 ))
install -d -m 0755 "$CONF_DIR" "$LOG_DIR" "$STATE_DIR/slurmctld" "$STATE_DIR/slurmd" "$RUN_DIR"
cat > "$CONF_DIR/slurm.conf" <<EOF
# Written by tests/cluster/start_slurm.sh: one node, this machine.
ClusterName=local
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/affinity
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=task=1
JobAcctGatherParams=OverMemoryKill
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$LOG_DIR/jobcomp.log
MinJobAge=3600
StateSaveLocation=$STATE_DIR/slurmctld
SlurmdSpoolDir=$STATE_DIR/slurmd
SlurmctldPidFile=$RUN_DIR/slurmctld.pid
SlurmdPidFile=$RUN_DIR/slurmd.pid
SlurmctldLogFile=$LOG_DIR/slurmctld.log
SlurmdLogFile=$LOG_DIR/slurmd.log
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

stop
for _ in $(seq 50); do
    pgrep -x slurmctld >/dev/null || pgrep -x slurmd >/dev/null || break
    sleep 0.1
done
/usr/sbin/slurmctld
/usr/sbin/slurmd

# Ready when the node is idle (not merely up): then a job submitted now starts at once.
state=""
for _ in $(seq 120); do
    state=$(sinfo --noheader --nodes="$host" --format=%T 2>/dev/null || true)
    [[ $state == idle ]] && break
    if [[ $state == down* || $state == drain* ]]; then
        scontrol update nodename="$host" state=resume 2>/dev/null || true
    fi
    sleep 0.5
done
t2=$(date +%s.%N)
if [[ $state != idle ]]; then
    echo "start_slurm.sh: node $host is '${state:-not reported}', not idle, after 60 s; see $LOG_DIR/" >&2
    exit 1
fi
awk -v h="$host" -v c="$cpus" -v m="$mem_mb" -v a="$t0" -v b="$t1" -v e="$t2" 'BEGIN {
    printf "start_slurm.sh: SLURM up, node %s idle (%s CPUs, %s MB); install %.1f s, start %.1f s\n", h, c, m, b - a, e - b }'
