#!/usr/bin/env bash
# CI: the execution layer against a real Dask cluster on loopback (issue 12).
#
# Starts `dask scheduler` on 127.0.0.1 (a free port chosen by the scheduler, read back from its
# scheduler file) and `dask worker --nworkers 2 --nthreads 1`, waits (bounded) until both
# workers are connected, then runs a small `wmrctl montecarlo` and a small `wmrctl sweep` once
# through `--scheduler tcp://127.0.0.1:PORT` and once on the local backend, and compares the two
# output folders file by file, byte for byte (`cmp`; every file, whatever its name). It also
# checks that the scheduler did receive the tasks, so that a silent local fall-back cannot pass.
# The scheduler and the workers are stopped by a trap on every way out (success, failure,
# Ctrl-C, SIGTERM from `timeout`); every step is bounded in time.
#
# Run alone from the repository with the dask extra installed: `bash .ci/cluster_check.sh`
# (`.ci/run` calls it). Environment: CLUSTER_CHECK_STEP_TIMEOUT (seconds per command, 300).
set -euo pipefail
cd "$(dirname "$0")/.."

STEP_TIMEOUT=${CLUSTER_CHECK_STEP_TIMEOUT:-300}
work=$(mktemp -d "${TMPDIR:-/tmp}/wmrctl-cluster-check.XXXXXX")
pgids=()
step=""  # the wmrctl command running now (its `timeout`), stopped by the trap too

stop_group() {
    # $1: the process group of one background service (its leader's pid, see `setsid` below).
    local pg=$1 i
    kill -TERM -- "-$pg" 2>/dev/null || return 0
    for i in $(seq 1 100); do  # up to 10 s for a clean shutdown, then SIGKILL
        kill -0 -- "-$pg" 2>/dev/null || return 0
        sleep 0.1
    done
    echo "cluster check: process group $pg did not stop on SIGTERM; killing it" >&2
    kill -KILL -- "-$pg" 2>/dev/null || true
}

cleanup() {
    local status=$? pg
    trap - EXIT INT TERM
    if [[ -n $step ]]; then
        kill -TERM "$step" 2>/dev/null || true  # timeout passes it on to the command
        wait "$step" 2>/dev/null || true
    fi
    # Workers first, so that they do not log a lost scheduler while it shuts down.
    for ((i = ${#pgids[@]} - 1; i >= 0; i--)); do
        stop_group "${pgids[i]}"
    done
    for pg in "${pgids[@]}"; do
        if kill -0 -- "-$pg" 2>/dev/null; then
            echo "cluster check: processes of group $pg are still running" >&2
            status=1
        fi
    done
    if ((status != 0)); then
        echo "cluster check FAILED (exit $status); scheduler and worker logs:" >&2
        tail -n 30 "$work"/*.log >&2 2>/dev/null || true
    fi
    rm -rf "$work"
    exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

start() {
    # $1: log name; the rest: the command. Each service is the leader of its own process group
    # (setsid; this script has no job control, so setsid execs in place and $! is the leader),
    # so that the trap stops the service with all its children (the worker's nannies and their
    # worker processes) and nothing else.
    local log=$1
    shift
    setsid "$@" >"$work/$log.log" 2>&1 &
    pgids+=("$!")
}

# --- The cluster ----------------------------------------------------------------------------
start scheduler dask scheduler --host 127.0.0.1 --port 0 --no-dashboard \
    --scheduler-file "$work/scheduler.json" --idle-timeout 3600
address=$(timeout 60 python - "$work/scheduler.json" <<'EOF'
import json, sys, time
from pathlib import Path

path = Path(sys.argv[1])
deadline = time.monotonic() + 55
while time.monotonic() < deadline:
    try:
        print(json.loads(path.read_text())["address"])
        break
    except (OSError, ValueError, KeyError):  # not written yet, or half written
        time.sleep(0.2)
else:
    sys.exit("cluster check: the scheduler wrote no scheduler file within 55 s")
EOF
)
case "$address" in
    tcp://127.0.0.1:*) ;;
    *) echo "cluster check: unexpected scheduler address '$address'" >&2; exit 1 ;;
esac
echo "cluster check: scheduler at $address"

# --death-timeout: should this script die without its trap (SIGKILL), the workers still stop
# once the scheduler is gone, and the scheduler after an hour idle (--idle-timeout above).
start workers dask worker "$address" --nworkers 2 --nthreads 1 --no-dashboard \
    --local-directory "$work/worker-space" --death-timeout 60

# Bounded wait until both workers are connected; prints the scheduler's transition count (a
# counter of task state changes) so that the runs below can be shown to have used the cluster.
scheduler_activity() {
    timeout 90 python - "$address" "$@" <<'EOF'
import sys

import distributed

with distributed.Client(sys.argv[1], timeout="30s") as client:
    if len(sys.argv) > 2:
        client.wait_for_workers(int(sys.argv[2]), timeout=60)
    print(client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.transition_counter))
EOF
}
before=$(scheduler_activity 2)
echo "cluster check: 2 workers connected"

# --- The studies, on the cluster and locally --------------------------------------------------
# A short scenario: the built-in one cut to 5 s (every other key as printed by wmrctl scenario).
timeout 60 wmrctl scenario | sed 's/^duration = 60\.0 /duration = 5.0 /' >"$work/short.toml"
grep -q '^duration = 5.0 ' "$work/short.toml" || {
    echo "cluster check: could not set the scenario's duration" >&2
    exit 1
}

bounded() {
    # `timeout SECONDS CMD...` in the background and waited for: bash runs a trap only between
    # commands, and `wait` returns on a signal while a foreground command would not.
    timeout "$STEP_TIMEOUT" "$@" &
    step=$!
    local rc=0
    wait "$step" || rc=$?
    step=""
    return "$rc"
}

run_both() {
    # $1: name; the rest: a wmrctl command without --out / --scheduler.
    local name=$1
    shift
    bounded "$@" --scheduler "$address" --out "$work/$name-cluster" >/dev/null
    bounded "$@" --scheduler local --out "$work/$name-local" >/dev/null
    compare "$work/$name-cluster" "$work/$name-local" "$name"
}

compare() {
    # Same file names, then the same bytes in every file.
    local a=$1 b=$2 name=$3 f n=0
    if ! diff <(cd "$a" && find . -type f | sort) <(cd "$b" && find . -type f | sort) >&2; then
        echo "cluster check: $name: the two folders hold different files" >&2
        exit 1
    fi
    while IFS= read -r f; do
        cmp "$a/$f" "$b/$f"
        n=$((n + 1))
    done < <(cd "$a" && find . -type f | sort)
    ((n > 1)) || { echo "cluster check: $name wrote no output" >&2; exit 1; }
    echo "cluster check: $name: $n files byte-identical on the cluster and locally"
}

run_both montecarlo wmrctl montecarlo "$work/short.toml" --runs 36 --seed 3
run_both sweep wmrctl sweep "$work/short.toml" \
    --grid plant.uncertainty=-0.3:0.3:3 --grid 'disturbance.amplitude[x]=0:0.08:3' \
    --controllers fuzzy,backstepping --seeds 2

after=$(scheduler_activity)
if ((after <= before)); then
    echo "cluster check: the scheduler saw no task (transitions $before -> $after)" >&2
    exit 1
fi
echo "cluster check: passed (scheduler transitions $before -> $after)"
