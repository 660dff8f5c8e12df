#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine (Debian slurm-wlm + munge), for the tests and for
# a workstation user who wants a queue.
#   scripts/slurm-local.sh start    install the packages if missing, write a slurm.conf for this
#                                   host and its cores under $SLURM_LOCAL (default: a folder of its own
#                                   under /run, named after this checkout's path; see below), start
#                                   munged, slurmctld and slurmd; wait until the node is idle
#   scripts/slurm-local.sh stop     stop exactly the processes start started (their pid files)
#   scripts/slurm-local.sh status   what runs, and sinfo
# Needs root (slurmd runs jobs as their users; the daemons use the packages' own users).
# The daemons' state (munge's socket, log, pid and seed files; Slurm's config, spool and logs)
# lives outside the checkout: munged runs as user munge and slurmctld as user slurm, and neither
# can enter a checkout under a private (0700) folder such as /root or a `mktemp -d`. The default
# folder, /run/dembreak-slurm-<hash of the checkout's path> (/var/tmp when /run is not
# writable), is reachable by both, one per checkout, and /run is emptied at boot, so no stale
# pid file outlives the daemons it names.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -n "${SLURM_LOCAL:-}" ]; then
  case "$SLURM_LOCAL" in /*) base="$SLURM_LOCAL" ;; *) base="$(pwd)/$SLURM_LOCAL" ;; esac
else
  runroot=/run
  [ -w "$runroot" ] || runroot=/var/tmp
  base="$runroot/dembreak-slurm-$(pwd | sha1sum | cut -c1-12)"
fi
conf="$base/etc/slurm.conf"
pids="$base/run"

need_root() {
  if [ "$(id -u)" -ne 0 ]; then echo "slurm-local: needs root (it starts munged, slurmctld and slurmd)" >&2; exit 1; fi
}

install() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null || ! command -v sbatch >/dev/null; then
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
  fi
}

alive() { [ -f "$pids/$1.pid" ] && kill -0 "$(cat "$pids/$1.pid" 2>/dev/null)" 2>/dev/null; }

start() {
  need_root
  install
  mkdir -p "$base/etc" "$base/spool/ctld" "$base/spool/d" "$base/log" "$pids" "$base/munge"
  chmod 0755 "$base" "$base/etc" "$base/spool"
  local up="$base"
  while [ "$up" != / ]; do   # every folder above must let the daemons' users through
    up="$(dirname "$up")"
    if ! runuser -u munge -- test -x "$up"; then
      echo "slurm-local: user munge cannot enter $up; set SLURM_LOCAL to a folder it can reach" >&2; exit 1
    fi
  done
  chown -R slurm:slurm "$base/spool" "$base/log"
  chown munge:munge "$base/munge"
  chmod 0700 "$base/munge"
  chgrp munge "$pids" && chmod 0775 "$pids"   # munged (user munge) writes its pid file there
  local host cpus mem
  host="$(hostname -s)"
  cpus="$(nproc)"
  mem="$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
  cat > "$conf" <<EOF
ClusterName=dembreak-local
SlurmctldHost=$host
AuthType=auth/munge
CryptoType=crypto/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmUser=slurm
SlurmdUser=root
StateSaveLocation=$base/spool/ctld
SlurmdSpoolDir=$base/spool/d
SlurmctldPidFile=$pids/slurmctld.pid
SlurmdPidFile=$pids/slurmd.pid
SlurmctldLogFile=$base/log/slurmctld.log
SlurmdLogFile=$base/log/slurmd.log
SlurmctldPort=${SLURM_LOCAL_PORT:-6817}
SlurmdPort=$(( ${SLURM_LOCAL_PORT:-6817} + 1 ))
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2,bf_interval=2
MinJobAge=300
KillWait=30
InactiveLimit=0
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
  export SLURM_CONF="$conf"
  if ! alive munged; then
    mkdir -p /run/munge && chown munge:munge /run/munge
    runuser -u munge -- /usr/sbin/munged --pid-file="$pids/munged.pid" --socket=/run/munge/munge.socket.2 \
      --log-file="$base/munge/munged.log" --seed-file="$base/munge/munged.seed" --force
  fi
  alive slurmctld || /usr/sbin/slurmctld -f "$conf"
  alive slurmd || /usr/sbin/slurmd -f "$conf"
  for _ in $(seq 1 60); do
    if sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
      echo "slurm-local: up (SLURM_CONF=$conf); node $host, $cpus CPUs, partition local"
      return 0
    fi
    sleep 0.5
  done
  echo "slurm-local: the node did not come up; see $base/log/" >&2
  sinfo >&2 || true
  exit 1
}

stop() {
  local d
  for d in slurmd slurmctld munged; do
    if alive "$d"; then
      local pid
      pid="$(cat "$pids/$d.pid")"
      kill "$pid" || true
      for _ in $(seq 1 40); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
      if kill -0 "$pid" 2>/dev/null; then kill -9 "$pid" || true; fi
    fi
    rm -f "$pids/$d.pid"
  done
  echo "slurm-local: stopped"
}

status() {
  local d
  for d in munged slurmctld slurmd; do
    if alive "$d"; then echo "$d: running (pid $(cat "$pids/$d.pid"))"; else echo "$d: not running"; fi
  done
  if alive slurmctld; then SLURM_CONF="$conf" sinfo; fi
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  env) echo "export SLURM_CONF=$conf" ;;
  where) echo "$base" ;;
  *) echo "usage: scripts/slurm-local.sh start|stop|status|env|where" >&2; exit 2 ;;
esac
