#!/usr/bin/env bash
# Stop the daemons .ci/slurm_up.sh started (by the pid files it kept in $SLURM_DIR/run), newest
# first; a daemon it found already running (e.g. the system's munged) has no pid file there and
# is left alone. `--purge` also deletes $SLURM_DIR (configs, state, logs, database).
set -uo pipefail
DIR=${SLURM_DIR:-/tmp/slidebench-slurm}
for name in slurmd slurmctld slurmdbd mysqld munged; do
  pidfile="$DIR/run/$name.pid"
  [ -f "$pidfile" ] || continue
  pid=$(cat "$pidfile")
  if kill -0 "$pid" 2>/dev/null; then
    kill "$pid"
    for _ in $(seq 80); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
    kill -0 "$pid" 2>/dev/null && { echo "slurm_down.sh: $name ($pid) ignored SIGTERM; SIGKILL"; kill -9 "$pid"; }
  fi
  rm -f "$pidfile"
done
if [ "${1:-}" = "--purge" ]; then
  rm -rf "$DIR"
fi
echo "slurm_down.sh: stopped"
