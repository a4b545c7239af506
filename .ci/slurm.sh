#!/usr/bin/env bash
# CI step: a real single-node Slurm cluster (Debian slurm-wlm + munge, bound to 127.0.0.1) runs the example
# campaign through snakemake-executor-plugin-slurm; its artefacts must be identical to a local run's; the cluster
# is torn down leaving no process behind. Fails loudly if apt, munge or Slurm are unavailable.
# Usage (as root, from anywhere):  bash .ci/slurm.sh [venv]      (default venv: .venv-ci, else .venv)
# Traps handled (docs/dependencies.md §5): config at /etc/slurm/slurm.conf (the job step drops SLURM_CONF),
# no accounting -> status command squeue with MinJobAge >= 3 x init seconds, runs wrapped in `timeout -k`.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO=$PWD
VENV=${1:-}
if [ -z "$VENV" ]; then if [ -x .venv-ci/bin/python ]; then VENV=.venv-ci; else VENV=.venv; fi; fi
case $VENV in /*) PY=$VENV/bin/python ;; *) PY=$REPO/$VENV/bin/python ;; esac
# import imod from this tree (also in the Slurm jobs, which inherit the environment), whatever the venv points to
export PYTHONPATH="$REPO/workflow${PYTHONPATH:+:$PYTHONPATH}"
CAMPAIGN=${CAMPAIGN:-example}
export OPENBLAS_NUM_THREADS=1 MPLCONFIGDIR="${MPLCONFIGDIR:-/tmp/imod-mpl}" XDG_CACHE_HOME="${XDG_CACHE_HOME:-/tmp/imod-xdg}"
mkdir -p "$MPLCONFIGDIR"
t0=$(date +%s)
log() { echo "[slurm.sh $(( $(date +%s) - t0 )) s] $*"; }
die() { echo "[slurm.sh] FAILED: $*" >&2; exit 1; }

[ "$(id -u)" = 0 ] || die "needs root (starts munged, slurmctld, slurmd)"
"$PY" -c "import snakemake_executor_plugin_slurm" || die "snakemake-executor-plugin-slurm missing in $VENV"
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  log "installing slurm-wlm and munge (apt-get)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq || die "apt-get update"
  apt-get install -y -qq slurm-wlm munge >/dev/null || die "apt-get install slurm-wlm munge"
fi
[ -e /etc/slurm/slurm.conf ] && die "/etc/slurm/slurm.conf exists: not overwriting a real cluster's config"

S=$(mktemp -d /tmp/imod-slurm.XXXXXX)
chmod 755 "$S"
PIDS=()
cleanup() {
  set +e
  if [ -e /etc/slurm/slurm.conf ]; then
    scancel --user=root >/dev/null 2>&1
    for _ in $(seq 30); do [ -z "$(squeue -h 2>/dev/null)" ] && break; sleep 1; done
  fi
  # slurmd, slurmctld, munged: in that order, TERM then KILL, by PID
  for (( i=${#PIDS[@]}-1; i>=0; i-- )); do
    pid=${PIDS[$i]}
    kill -TERM "$pid" 2>/dev/null
    for _ in $(seq 20); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
    kill -KILL "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
  done
  [ -L /etc/slurm/slurm.conf ] && rm -f /etc/slurm/slurm.conf
  rm -rf "$S"
  left=$(ps -eo pid,comm | grep -E ' (slurmctld|slurmd|slurmstepd|munged)$' || true)
  if [ -n "$left" ]; then echo "[slurm.sh] processes left behind: $left" >&2; exit 1; fi
}
trap cleanup EXIT
trap 'exit 143' TERM INT

# ---- munge (own key and socket in the scratch folder)
mkdir -p "$S/munge" "$S/state" "$S/spool" "$S/log" "$S/run"
chmod 755 "$S/munge"
dd if=/dev/urandom of="$S/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$S/munge/munge.key"
munged -F --force --socket="$S/munge/munge.socket" --key-file="$S/munge/munge.key" \
  --pid-file="$S/munge/munged.pid" --log-file="$S/log/munged.log" --seed-file="$S/munge/seed" \
  >"$S/log/munged.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 20); do [ -S "$S/munge/munge.socket" ] && break; sleep 0.25; done
munge -n --socket="$S/munge/munge.socket" | unmunge --socket="$S/munge/munge.socket" >/dev/null \
  || die "munge credential round trip"

# ---- Slurm: one node, 127.0.0.1 only, no accounting
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
cat > "$S/slurm.conf" <<CONF
ClusterName=imodci
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$S/munge/munge.socket
CredType=cred/munge
CommunicationParameters=NoCtldInAddrAny,NoInAddrAny
StateSaveLocation=$S/state
SlurmdSpoolDir=$S/spool
SlurmctldPidFile=$S/run/slurmctld.pid
SlurmdPidFile=$S/run/slurmd.pid
SlurmctldLogFile=$S/log/slurmctld.log
SlurmdLogFile=$S/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
MinJobAge=300
MailProg=/bin/true
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
ReturnToService=2
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
mkdir -p /etc/slurm
ln -s "$S/slurm.conf" /etc/slurm/slurm.conf
unset SLURM_CONF
slurmctld -D >"$S/log/slurmctld.out" 2>&1 &
PIDS+=($!)
sleep 1
slurmd -D -N localhost >"$S/log/slurmd.out" 2>&1 &
PIDS+=($!)
ok=
for _ in $(seq 60); do
  if sinfo -h -o %t 2>/dev/null | grep -qx idle; then ok=1; break; fi
  sleep 0.5
done
[ -n "$ok" ] || { cat "$S"/log/*; die "Slurm node did not come up idle"; }
timeout -k 5 30 srun -N1 -t 1 hostname >/dev/null || { cat "$S"/log/*; die "srun on the test cluster"; }
log "cluster up: $(sinfo -h -o '%P %D %t %c CPUs')"

# ---- the example campaign: locally, then through Slurm, in two fresh working directories
run_dir() { local d="$S/$1"; mkdir -p "$d"; cp -r "$REPO/config" "$REPO/data" "$d/"; echo "$d"; }
SMK=("$PY" -m snakemake --snakefile "$REPO/Snakefile")
LOCAL=$(run_dir local)
SLURM=$(run_dir slurm)
# local: the default one job per condition (campaign.chain: true, rule case_chain); Slurm: one job per
# stage and case, packed by the profile's groups into one Slurm job per case (campaign.chain: false). Identical
# artefacts below therefore also compare the two paths.
sed -i 's/^campaign:$/campaign:\n  chain: false/' "$SLURM/config/campaigns/$CAMPAIGN.yaml"
grep -q '^  chain: false$' "$SLURM/config/campaigns/$CAMPAIGN.yaml" || die "could not set campaign.chain: false"
tl=$(date +%s)
( cd "$LOCAL" && timeout -k 10 600 "${SMK[@]}" --cores "$cpus" --configfile "config/campaigns/$CAMPAIGN.yaml" \
    >"$S/log/local.out" 2>&1 ) || { tail -50 "$S/log/local.out"; die "local campaign run"; }
log "local run (--cores $cpus): $(( $(date +%s) - tl )) s"
ts=$(date +%s)
( cd "$SLURM" && timeout -k 10 900 "${SMK[@]}" --profile "$REPO/profiles/slurm" --jobs "$cpus" \
    --slurm-status-command squeue --slurm-init-seconds-before-status-checks 2 --latency-wait 5 \
    --configfile "config/campaigns/$CAMPAIGN.yaml" >"$S/log/slurm.out" 2>&1 ) \
  || { tail -80 "$S/log/slurm.out"; tail -30 "$S"/log/slurmctld.log; die "campaign run through Slurm"; }
log "Slurm run (--jobs $cpus): $(( $(date +%s) - ts )) s"
grep -q "Job .* has been submitted with SLURM jobid" "$S/log/slurm.out" || die "no job went through Slurm"
log "Slurm jobs submitted: $(grep -c 'has been submitted with SLURM jobid' "$S/log/slurm.out")"
# the light rules (localrule: True) run beside Snakemake, never as Slurm jobs
for r in campaign_aggregate campaign_report; do
  grep -q "^localrule $r:" "$S/log/slurm.out" || die "rule $r did not run as a local rule"
  ! grep -q "^rule $r:" "$S/log/slurm.out" || die "rule $r went to Slurm (it is a localrule)"
done

# ---- identical artefact data
"$PY" - "$LOCAL" "$SLURM" "$CAMPAIGN" <<'PYCODE'
import sys
from pathlib import Path

import xarray as xr

a, b, name = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
n = 0
files = sorted((a / "results").rglob("*"), key=lambda p: (p.relative_to(a).parts[1] == "campaigns", str(p)))
for f in files:
    rel = f.relative_to(a)
    if not f.is_file() or rel.parts[1] in ("logs", "benchmarks") or rel.name == "runtimes.tsv":
        continue
    g = b / rel
    assert g.is_file(), f"missing in the Slurm run: {rel}"
    if f.suffix == ".nc":
        with xr.open_dataset(f) as x, xr.open_dataset(g) as y:
            assert x.identical(y), f"{rel} differs in:\n" + "".join(f"  {k}\n" for k in x.variables if k not in y or not x[k].identical(y[k]))
    elif f.suffix in (".fits", ".png", ".json"):
        assert f.read_bytes() == g.read_bytes(), f"bytes differ: {rel}"
    elif f.name == "report.html":
        # identical up to the run-time table (wall times differ between runs by nature)
        cut = "<h2>Run times per rule"
        assert f.read_text().split(cut)[0] == g.read_text().split(cut)[0], f"report differs: {rel}"
    else:
        continue
    n += 1
extra = {p.relative_to(b) for p in (b / "results").rglob("*.nc")} - {p.relative_to(a) for p in (a / "results").rglob("*.nc")}
assert not extra, f"only in the Slurm run: {sorted(map(str, extra))}"
assert n > 20, f"only {n} artefacts compared"
print(f"identical: {n} artefacts of campaign {name!r} (netCDF data+attrs, FITS/PNG/JSON bytes)")
PYCODE
log "Slurm and local runs give identical artefacts"
