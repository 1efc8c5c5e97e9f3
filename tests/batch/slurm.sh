#!/usr/bin/env bash
# A one-node Slurm cluster of its own, end to end: a private munged and slurmctld + slurmd on free ports
# with per-run state, each campaign (the catalogue, a 200-entry Monte Carlo) unsharded, then as a 4-task
# job array of supervisor/campaigns/campaign.sbatch (the block of supervisor/campaigns/README.md), merged;
# the merge must equal the unsharded run. Every daemon it starts is stopped by pid on every exit path, its
# jobs cancelled first and their slurmstepd waited for. Usage (as root): slurm.sh WORK (empty or new).
# WORK/pids lists what it started, for the caller to check nothing is left.
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
. "$REPO/tests/batch/lib.sh"
[ $# = 1 ] || fail "usage: slurm.sh WORK"
[ "$(id -u)" = 0 ] || fail "needs root (slurmd runs jobs as their user; munged runs as munge)"
need munged mungekey munge unmunge slurmctld slurmd sbatch srun sinfo scontrol scancel setpriv chrt
id munge >/dev/null 2>&1 || fail "no munge user: install munge"
work=$1
mkdir -p "$work"
work=$(cd "$work" && pwd)
# munged needs every directory above its socket traversable by all.
chmod 0711 "$work"
use_eha
munged_pid= ctld_pid= slurmd_pid=
started() { echo "$1 $2" >>"$work/pids"; }

# slurmstepd (one per running job step) is double-forked away from slurmd: ours are those whose job
# environment holds this run's SLURM_CONF.
our_stepds() {
    local p
    for p in $(pgrep -x slurmstepd 2>/dev/null || true); do
        if tr '\0' '\n' 2>/dev/null <"/proc/$p/environ" | grep -qx "SLURM_CONF=$SLURM_CONF"; then
            echo "$p"
        fi
    done
}

cleanup() {
    local rc=$? p i
    trap - EXIT INT TERM
    stop_group "$bg_pid"
    if [ -n "$ctld_pid" ]; then
        timeout 10 scancel --quiet --user=root 2>/dev/null || true
        # The steps end once their jobs are cancelled; wait for them (bounded), then end them.
        for i in $(seq 100); do
            [ -z "$(our_stepds)" ] && break
            sleep 0.1
        done
        for p in $(our_stepds); do
            echo "slurm.sh: slurmstepd $p still running: ending it" >&2
            stop_pid "$p" 5
        done
    fi
    # In reverse order of starting.
    stop_pid "$slurmd_pid"
    stop_pid "$ctld_pid"
    stop_pid "$munged_pid"
    if [ "$rc" != 0 ]; then
        for f in "$work"/slurm/*.log "$work"/munge/munged.log; do
            [ -f "$f" ] && { echo "== $f" >&2; tail -15 "$f" >&2; }
        done
    fi
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# munge: a key of its own, its socket, pid, log and seed in WORK/munge.
m=$work/munge
mkdir -p "$m"
mungekey -c -k "$m/munge.key" -b 1024 >/dev/null
chown -R munge:munge "$m"
chmod 0711 "$m"
chmod 0400 "$m/munge.key"
sock=$m/munge.socket
setpriv --reuid=munge --regid=munge --init-groups munged -F --key-file="$m/munge.key" --socket="$sock" \
    --pid-file="$m/munged.pid" --log-file="$m/munged.log" --seed-file="$m/munged.seed" >"$m/munged.out" 2>&1 &
munged_pid=$!
started "$munged_pid" munged
for i in $(seq 100); do
    if echo ok | munge --socket="$sock" 2>/dev/null | unmunge --socket="$sock" >/dev/null 2>&1; then break; fi
    [ "$i" = 100 ] && fail "munged did not answer within 10 s"
    sleep 0.1
done

# Two free TCP ports (nothing listening on them now).
free_port() {
    local p
    while :; do
        p=$((20000 + RANDOM % 40000))
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null && [ "$p" != "${1:-}" ]; then
            echo "$p"
            return
        fi
    done
}
ctld_port=$(free_port)
d_port=$(free_port "$ctld_port")

s=$work/slurm
mkdir -p "$s/state" "$s/spool" "$work/logs"
host=$(hostname -s)
node=$(slurmd -C | head -1)
case $node in NodeName=*) ;; *) fail "slurmd -C printed no node line: $node" ;; esac
cat >"$s/slurm.conf" <<CONF
ClusterName=eha-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
SlurmctldPort=$ctld_port
SlurmdPort=$d_port
StateSaveLocation=$s/state
SlurmdSpoolDir=$s/spool
SlurmctldPidFile=$s/slurmctld.pid
SlurmdPidFile=$s/slurmd.pid
SlurmctldLogFile=$s/slurmctld.log
SlurmdLogFile=$s/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MailProg=/bin/true
MpiDefault=none
SwitchType=switch/none
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=eha Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$s/slurm.conf
slurmctld -D >"$s/slurmctld.out" 2>&1 &
ctld_pid=$!
started "$ctld_pid" slurmctld
slurmd -D >"$s/slurmd.out" 2>&1 &
slurmd_pid=$!
started "$slurmd_pid" slurmd
for i in $(seq 300); do
    state=$(sinfo -h -o %T 2>/dev/null || true)
    [ "$state" = idle ] && break
    [ "$i" = 300 ] && fail "the node is not idle after 30 s (sinfo: '$state')"
    sleep 0.1
done
echo "slurm: node $host idle (slurmctld port $ctld_port, slurmd port $d_port)"
# What a job may do here (information for the notes, not a condition): SCHED_FIFO inside a job.
if timeout 60 srun --quiet chrt -f 1 true 2>/dev/null; then
    echo "slurm: SCHED_FIFO inside a job: allowed (task/none: no cgroup of the job's own)"
else
    echo "slurm: SCHED_FIFO inside a job: refused"
fi

# The seconds from the first task's start to the last task's end of job array $1 (scontrol, 1 s resolution).
array_span() {
    scontrol -o show job "$1" | awk '
        { for (i = 1; i <= NF; i++) { split($i, kv, "=");
              if (kv[1] == "StartTime") s[NR] = kv[2]; if (kv[1] == "EndTime") e[NR] = kv[2] } }
        END { for (k in s) { if (min == "" || s[k] < min) min = s[k]; if (e[k] > max) max = e[k] }
              print min, max }' | {
        read -r a b
        echo $(($(date -d "$b" +%s) - $(date -d "$a" +%s)))
    }
}

write_mc200 "$work"
for c in $CAMPAIGNS; do
    run_whole "$c" "$work"
    t0=$(now)
    # The job array, as campaign.sbatch's header says; --wait returns once every task has ended, with the
    # highest exit code of them.
    in_bg timeout 900 sbatch --parsable --wait --array=1-4 --output="$work/logs/$c-%A_%a.log" \
        --chdir="$work" "$REPO/supervisor/campaigns/campaign.sbatch" \
        "$(campaign_arg "$c" "$work")" "$work/slurm-$c" 4 >"$work/sbatch-$c.out" ||
        { tail -n 5 "$work"/logs/"$c"-*.log >&2 || true; fail "$c: the job array failed"; }
    jid=$(head -1 "$work/sbatch-$c.out")
    echo "timing: $c as a 4-task job array (job $jid): sbatch --wait returned after $(since "$t0") s;" \
        "the tasks ran from the first start to the last end in $(array_span "$jid") s"
    eha campaign merge "$work/slurm-$c"/{1,2,3,4} --out "$work/slurm-$c/merged" >"$work/merge-$c.log" 2>&1 ||
        { cat "$work/merge-$c.log" >&2; fail "$c: the merge failed"; }
    same_results "$work/whole-$c" "$work/slurm-$c/merged"
done
echo "slurm.sh: ok"
