#!/usr/bin/env bash
# A single-node Slurm on this machine, for testing `splat sweep --slurm` (tests/sweep.rs).
#
#   scripts/slurm_local.sh start   installs slurm-wlm and munge from Debian if missing (root), writes a private
#                                  slurm.conf under $SPLAT_SLURM_DIR (default /tmp/splat_slurm), starts munged
#                                  (unless one runs), slurmctld and slurmd, and waits until the node is idle.
#                                  Prints the line `export SLURM_CONF=...` that clients need.
#   scripts/slurm_local.sh stop    ends exactly the daemons `start` started (their pid files), nothing else.
#   scripts/slurm_local.sh status  says whether they run.
#
# The daemons run as root with no cgroups (proctrack/linuxproc, task/none), so it works in containers.
set -euo pipefail

DIR="${SPLAT_SLURM_DIR:-/tmp/splat_slurm}"
CONF="$DIR/slurm.conf"
# Seconds `start` waits for the node to come up.
WAIT_S="${SPLAT_SLURM_WAIT_S:-60}"

need_root() {
    if [ "$(id -u)" -ne 0 ]; then
        echo "slurm_local.sh: $1 needs root (the daemons run as root here)" >&2
        exit 1
    fi
}

install_missing() {
    local need=()
    command -v slurmctld >/dev/null 2>&1 || need+=(slurm-wlm)
    command -v munged >/dev/null 2>&1 || need+=(munge)
    if [ ${#need[@]} -gt 0 ]; then
        export DEBIAN_FRONTEND=noninteractive
        apt-get install -y "${need[@]}" || { apt-get update && apt-get install -y "${need[@]}"; }
    fi
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
    need_root start
    install_missing
    mkdir -p "$DIR/state" "$DIR/spool" "$DIR/munge"
    local host cpus mem
    host="$(hostname -s)"
    cpus="$(nproc)"
    mem="$(awk '/MemTotal/ { print int($2 / 1024 / 2) }' /proc/meminfo)"
    cat >"$CONF" <<EOF
ClusterName=splatlocal
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$DIR/munge/munge.socket.2
CredType=cred/munge
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
SlurmdTimeout=30
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
    # A private munge key (the package's /etc/munge/munge.key may be missing or unreadable on a fresh machine).
    if [ ! -s "$DIR/munge/munge.key" ]; then
        dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
    fi
    chmod 700 "$DIR/munge"
    chmod 600 "$DIR/munge/munge.key"
    if ! alive "$DIR/munged.pid"; then
        munged --force --socket="$DIR/munge/munge.socket.2" --pid-file="$DIR/munged.pid" \
            --log-file="$DIR/munged.log" --seed-file="$DIR/munge/munge.seed" --key-file="$DIR/munge/munge.key"
    fi
    alive "$DIR/slurmctld.pid" || slurmctld -f "$CONF"
    alive "$DIR/slurmd.pid" || slurmd -f "$CONF"
    local waited=0
    until SLURM_CONF="$CONF" sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; do
        if [ "$waited" -ge "$WAIT_S" ]; then
            echo "slurm_local.sh: the node did not come up within $WAIT_S s; logs in $DIR" >&2
            SLURM_CONF="$CONF" sinfo >&2 || true
            tail -n 20 "$DIR/slurmctld.log" "$DIR/slurmd.log" >&2 || true
            exit 1
        fi
        sleep 1
        waited=$((waited + 1))
    done
    echo "export SLURM_CONF=$CONF"
}

stop() {
    local f
    for f in slurmd slurmctld munged; do
        if alive "$DIR/$f.pid"; then
            kill "$(cat "$DIR/$f.pid")" || true
        fi
    done
    for f in slurmd slurmctld munged; do
        local n=0
        while alive "$DIR/$f.pid" && [ "$n" -lt 50 ]; do
            sleep 0.1
            n=$((n + 1))
        done
        rm -f "$DIR/$f.pid"
    done
}

status() {
    local f
    for f in munged slurmctld slurmd; do
        if alive "$DIR/$f.pid"; then echo "$f: running (pid $(cat "$DIR/$f.pid"))"; else echo "$f: stopped"; fi
    done
}

case "${1:-}" in
start) start ;;
stop) stop ;;
status) status ;;
*)
    echo "usage: $0 start|stop|status" >&2
    exit 2
    ;;
esac
