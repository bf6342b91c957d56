#!/usr/bin/env bash
# A real single-node Slurm on localhost for `nox -s slurm`: munge, MariaDB + slurmdbd (accounting:
# submitit reads job states with sacct), slurmctld and slurmd. Needs root and Debian/Ubuntu apt.
#
#   sudo .ci/slurm_up.sh            # installs slurm-wlm, slurmdbd, munge, mariadb-server if missing
#   export SLURM_CONF=/tmp/slidebench-slurm/slurm.conf
#   sudo .ci/slurm_down.sh          # stops exactly the daemons this script started
#
# Everything lives in $SLURM_DIR (default /tmp/slidebench-slurm): configs, state, logs, the
# database files and the pid files of the daemons started here (run/*.pid).
set -euo pipefail
DIR=${SLURM_DIR:-/tmp/slidebench-slurm}
CPUS=${SLURM_CPUS:-$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)}   # nproc obeys OMP_NUM_THREADS
DB_PORT=${SLURM_DB_PORT:-3307}

if [ "$(id -u)" != 0 ]; then
  echo "slurm_up.sh: needs root (apt-get and the Slurm daemons)" >&2
  exit 1
fi
if ! command -v slurmctld >/dev/null || ! command -v slurmdbd >/dev/null \
   || ! command -v munged >/dev/null || ! command -v mariadbd >/dev/null; then
  echo "slurm_up.sh: installing slurm-wlm slurmdbd munge mariadb-server"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm slurmdbd munge mariadb-server >/dev/null
fi

mkdir -p "$DIR"/{state,spool,log,run}
MEM_MB=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
wait_for() {  # wait_for SECONDS DESCRIPTION COMMAND...
  local seconds=$1 what=$2; shift 2
  for _ in $(seq "$((seconds * 4))"); do "$@" >/dev/null 2>&1 && return 0; sleep 0.25; done
  echo "slurm_up.sh: $what did not come up; logs in $DIR/log" >&2
  return 1
}

# munge: the key comes with the package; a munged already running (not ours) is left alone.
[ -f /etc/munge/munge.key ] || mungekey --create
install -d -o munge -g munge -m 0755 /run/munge
if ! alive /run/munge/munged.pid; then
  runuser -u munge -- munged
  wait_for 10 munged alive /run/munge/munged.pid
  cp /run/munge/munged.pid "$DIR/run/munged.pid"
fi

# MariaDB: a private instance (own data dir, port $DB_PORT on 127.0.0.1), not the system's.
if [ ! -d "$DIR/db/mysql" ]; then
  install -d -o mysql -g mysql "$DIR/db"
  mariadb-install-db --user=mysql --datadir="$DIR/db" --skip-test-db >"$DIR/log/mariadb-install.log" 2>&1
fi
if ! alive "$DIR/run/mysqld.pid"; then
  install -d -o mysql -g mysql "$DIR/run/mysql"
  setsid mariadbd --user=mysql --datadir="$DIR/db" --socket="$DIR/run/mysql/mysqld.sock" \
    --pid-file="$DIR/run/mysql/mysqld.pid" --bind-address=127.0.0.1 --port="$DB_PORT" \
    --log-error="$DIR/log/mariadb.log" </dev/null >/dev/null 2>&1 &
  wait_for 60 MariaDB mariadb --socket="$DIR/run/mysql/mysqld.sock" -uroot -e "select 1"
  cp "$DIR/run/mysql/mysqld.pid" "$DIR/run/mysqld.pid"
fi
mariadb --socket="$DIR/run/mysql/mysqld.sock" -uroot <<SQL
CREATE DATABASE IF NOT EXISTS slurm_acct_db;
CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm';
CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED BY 'slurm';
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';
SQL

cat >"$DIR/slurmdbd.conf" <<EOF
AuthType=auth/munge
DbdHost=localhost
DbdPort=6819
SlurmUser=root
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$DB_PORT
StorageUser=slurm
StoragePass=slurm
StorageLoc=slurm_acct_db
LogFile=$DIR/log/slurmdbd.log
PidFile=$DIR/run/slurmdbd.pid
EOF
chmod 600 "$DIR/slurmdbd.conf"

cat >"$DIR/slurm.conf" <<EOF
ClusterName=slidebench
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
AccountingStoragePort=6819
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$DIR/slurm.conf"

alive "$DIR/run/slurmdbd.pid" || slurmdbd
wait_for 30 slurmdbd sacctmgr -n list cluster
sacctmgr -i add cluster slidebench >/dev/null 2>&1 || true
alive "$DIR/run/slurmctld.pid" || slurmctld
wait_for 30 slurmctld scontrol ping
alive "$DIR/run/slurmd.pid" || slurmd -N localhost
wait_for 30 "the node" bash -c "sinfo -h -o %T | grep -q idle"
echo "slurm_up.sh: Slurm is up ($CPUS CPUs on localhost, accounting in MariaDB on port $DB_PORT)"
echo "export SLURM_CONF=$SLURM_CONF"
