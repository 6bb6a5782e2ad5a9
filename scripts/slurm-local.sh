#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for real, to test `glider sweep
# slurm`: installs Debian's munge, slurmctld, slurmd and slurm-client if
# missing (as root), writes a munge key and a slurm.conf into a temporary
# directory (ProctrackType=proctrack/linuxproc, TaskPlugin=task/none,
# SelectType=select/cons_tres with CR_CPU, one node = this host with its CPU
# count), starts munged, slurmctld and slurmd by hand (no systemd), plans a
# 2 x 2 sweep with a tiny config and budget (each cell trains for seconds),
# submits it with the scripts `glider sweep slurm` writes (the job array,
# the fallbacks with afterany, then collect with afterok), waits, checks that every cell finished and
# that summary.json holds them all, and stops the daemons it started by
# their PIDs (also on failure). Takes well under 3 minutes once `glider` is
# built; fails loudly (non-zero exit, the daemons' and jobs' logs printed).
#
# Usage: scripts/slurm-local.sh        (root; GLIDER=path overrides the binary)
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
start_s=$SECONDS

fail() { echo "slurm-local: FAILED: $*" >&2; exit 1; }
if [ "$(id -u)" -ne 0 ]; then
  # Root installs the packages and runs the daemons: build as this user, then sudo.
  command -v sudo >/dev/null || fail "must run as root (it installs packages and starts the Slurm daemons)"
  if [ -z "${GLIDER:-}" ]; then cargo build --release -q -p trainer --bin glider; fi
  exec sudo -E GLIDER="${GLIDER:-$repo/target/release/glider}" "$0" "$@"
fi

need=()
for p in munge slurmctld slurmd slurm-client; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  echo "slurm-local: installing ${need[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${need[@]}" >/dev/null
fi

G=${GLIDER:-$repo/target/release/glider}
if [ -z "${GLIDER:-}" ]; then
  cargo build --release -q -p trainer --bin glider
fi
[ -x "$G" ] || fail "no glider executable at $G"

T=$(mktemp -d /tmp/glider-slurm.XXXXXX)
chmod 700 "$T"
pids=()
ok=0
cleanup() {
  local rc=$?
  if [ -n "${jid:-}" ]; then scancel "$jid" 2>/dev/null || true; fi
  if [ -n "${fjid:-}" ]; then scancel "$fjid" 2>/dev/null || true; fi
  if [ -n "${cjid:-}" ]; then scancel "$cjid" 2>/dev/null || true; fi
  # The daemons this script started, newest first, by their PIDs.
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    kill "${pids[i]}" 2>/dev/null || true
  done
  for p in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$p" 2>/dev/null || true
  done
  if [ "$ok" -ne 1 ]; then
    echo "slurm-local: FAILED (exit $rc); logs:" >&2
    for f in "$T"/*.log "$T"/sweep/logs/*; do
      [ -f "$f" ] && { echo "---- $f" >&2; tail -n 40 "$f" >&2; }
    done
    [ "$rc" -eq 0 ] && rc=1
  fi
  rm -rf "$T"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

host=$(hostname -s)
cpus=$(nproc)
# Ports away from the defaults (6817/6818), so a real Slurm is not disturbed.
ctld_port=$((17000 + $$ % 1000))
slurmd_port=$((ctld_port + 1000))

dd if=/dev/urandom of="$T/munge.key" bs=1024 count=1 status=none
chmod 400 "$T/munge.key"
munged -F -f --key-file="$T/munge.key" --socket="$T/munge.socket" \
  --pid-file="$T/munged.pid" --log-file="$T/munged.log" --seed-file="$T/munged.seed" \
  >>"$T/munged.out.log" 2>&1 &
pids+=($!)

mkdir -p "$T/state" "$T/spool"
cat >"$T/slurm.conf" <<EOF
ClusterName=glider-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$T/munge.socket
CredType=cred/munge
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/slurmctld.log
SlurmdLogFile=$T/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$T/slurm.conf

for _ in $(seq 50); do [ -S "$T/munge.socket" ] && break; sleep 0.1; done
[ -S "$T/munge.socket" ] || fail "munged did not start"
slurmctld -D -f "$SLURM_CONF" >>"$T/slurmctld.out.log" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$host" >>"$T/slurmd.out.log" 2>&1 &
pids+=($!)

state=""
for _ in $(seq 60); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.5
done
[ "$state" = idle ] || fail "the node is not idle after 30 s (state: ${state:-none})"
echo "slurm-local: one-node cluster up ($host, $cpus CPUs) in $((SECONDS - start_s)) s"

# A 2 x 2 sweep, tiny: each cell trains a small network for 20000 steps.
D=$T/sweep
printf 'hidden = [8, 8]\nbatch_size = 16\nwarmup_steps = 512\nmemory_size = 4096\nsubsteps = 10\ncheckpoint_every = 4\n' >"$T/tiny.toml"
"$G" sweep plan --dir "$D" --rho 100,200 --beta 0.1,0.2 --objectives time \
  --steps 20000 --config "$T/tiny.toml"
out=$("$G" sweep slurm --dir "$D" --time 00:05:00 --cpus-per-task 1 --max-parallel 2)
echo "$out"
submit=$(echo "$out" | grep '^jid=') || fail "glider sweep slurm printed no array submit command"
fallback_cmd=$(echo "$out" | grep '^fjid=') || fail "glider sweep slurm printed no fallback submit command"
collect_cmd=$(echo "$out" | grep '^sbatch --dependency=afterok:') \
  || fail "glider sweep slurm printed no afterok collect command"
eval "$submit"
[ -n "${jid:-}" ] || fail "sbatch gave no job id"
jid=${jid%%;*}
eval "$fallback_cmd"
[ -n "${fjid:-}" ] || fail "the fallback job was not submitted"
fjid=${fjid%%;*}
cjid=$(eval "$collect_cmd" | awk '/Submitted batch job/ {print $4}')
[ -n "$cjid" ] || fail "the collect job was not submitted"
echo "slurm-local: array job $jid, fallback job $fjid, collect job $cjid"

for _ in $(seq 400); do
  [ -z "$(squeue -h -j "$jid,$fjid,$cjid" 2>/dev/null)" ] && break
  # A failed fallback job leaves collect waiting for good: fail now.
  if squeue -h -j "$cjid" -o %r 2>/dev/null | grep -q DependencyNeverSatisfied; then
    fail "the fallback job failed, so collect (afterok) never runs"
  fi
  sleep 0.5
done
[ -z "$(squeue -h -j "$jid,$fjid,$cjid" 2>/dev/null)" ] || fail "jobs still queued after 200 s: $(squeue -h -j "$jid,$fjid,$cjid")"

# Every array task, the fallbacks and collect left their logs; every cell
# finished; the tiny trainings miss the tolerance, so each cell's one
# applicable fallback (another seed: no cell is solved to start from) ran
# and is recorded; the summary holds them.
for i in 0 1 2 3; do
  [ -f "$D/logs/sweep_${jid}_$i.out" ] || fail "no log of array task $i"
done
[ -f "$D/logs/fallback_$fjid.out" ] || fail "no log of the fallback job"
grep -q "fallbacks: 4 trainings" "$D/logs/fallback_$fjid.out" || fail "the fallback job did not train 4 fallbacks"
for c in "$D"/cells/*/; do
  grep -q '"kind": "seed"' "$c/attempts.json" 2>/dev/null || fail "cell $(basename "$c") recorded no seed fallback"
done
[ -f "$D/summary.json" ] || fail "collect wrote no summary.json (did a cell fail? afterok)"
for c in "$D"/cells/*/; do
  n=$(basename "$c")
  [ -f "$c/$n.policy" ] && [ -f "$c/$n.json" ] || fail "cell $n has no policy"
done
[ "$(ls -d "$D"/cells/*/ | wc -l)" -eq 4 ] || fail "expected 4 cell directories"
grep -q '"planned": 4,' "$D/summary.json" || fail "summary.json: planned is not 4"
grep -q '"finished": 4,' "$D/summary.json" || fail "summary.json: finished is not 4"
[ "$(grep -c '"status": "finished"' "$D/summary.json")" -eq 4 ] || fail "summary.json does not hold 4 finished cells"
[ -f "$D/phase.svg" ] || fail "no phase.svg"
# A second run of a finished cell is a no-op.
SLURM_ARRAY_TASK_ID=2 "$G" sweep cell --dir "$D" | grep -q "already finished" || fail "a finished cell ran again"
ok=1
echo "slurm-local: OK: 4 cells trained as a Slurm job array, their fallbacks after it, collected with afterok ($((SECONDS - start_s)) s)"
