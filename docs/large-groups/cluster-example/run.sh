#!/usr/bin/env bash
# docs/cluster.md's measured example: square64-cut.toml trained serially and on a two-node
# Ray cluster started here with `ray start` (a head and a second node, one CPU each, on
# this machine), A and B interleaved, twice each; then the runs' numbers compared.
#
#   docs/large-groups/cluster-example/run.sh > docs/large-groups/cluster-example/run.txt
#
# Wall seconds and the driver's CPU seconds from bash's `time`; the cluster's CPU seconds
# (its raylets and GCS, every process whose command line names this cluster's --temp-dir,
# and their children, the Ray workers) read from /proc every 0.5 s during each run (a
# command's workers end with it, and a raylet does not collect their CPU time). Only this cluster's processes are
# stopped at the end, by their ids (`ray stop` would stop every Ray on the machine).
set -euo pipefail
cd "$(dirname "$0")/../../.."                      # the checkout
PYTHON=${PYTHON:-.venv/bin/python}
RAY=$(dirname "$PYTHON")/ray
HERE=docs/large-groups/cluster-example
OUT=${OUT:-runs/cluster-example}
TEMP=${TEMP_DIR:-/tmp/shapeform-cluster-example}
PORT=${PORT:-6391}
rm -rf "$OUT" && mkdir -p "$OUT"

export RAY_AUTH_MODE=token                         # one token for the nodes and the driver
RAY_AUTH_TOKEN=$("$PYTHON" -c "import secrets; print(secrets.token_hex(16))")
export RAY_AUTH_TOKEN

cluster_pids() {                                   # its processes, and their children (the
    local pid                                      # workers rename themselves ray::...)
    for pid in $(pgrep -f -- "$TEMP"); do echo "$pid"; pgrep -P "$pid" || true; done | sort -u
}
ticks_now() {                                      # "pid ticks" (utime + stime) of each
    local pid stat                                 # of the cluster's processes
    for pid in $(cluster_pids); do
        stat=$(cat "/proc/$pid/stat" 2>/dev/null) || continue
        stat=${stat##*) }                          # the fields after the command name
        read -r -a f <<< "$stat"
        echo "$pid $((f[11] + f[12]))"
    done
}
watch_cpu() { while :; do ticks_now >> "$1"; sleep 0.5; done; }
cpu_seconds() {                                    # CPU seconds in $2 (the largest reading
    awk -v hz="$(getconf CLK_TCK)" '               # per process) beyond those in $1
        FNR == NR { before[$1] = $2; next }
        $2 > most[$1] { most[$1] = $2 }
        END { for (p in most) s += most[p] - before[p]; printf "%.1f", s / hz }' "$1" "$2"
}
stop_cluster() {                                   # as `ray stop` does: SIGTERM, then after
    local pids wait=0                              # 15 s SIGKILL for what is left
    pids=$(cluster_pids)
    [ -z "$pids" ] && return
    kill $pids 2>/dev/null || true
    while [ -n "$(cluster_pids)" ] && [ $wait -lt 15 ]; do sleep 1; wait=$((wait + 1)); done
    pids=$(cluster_pids)
    [ -z "$pids" ] || kill -9 $pids 2>/dev/null || true
}
trap stop_cluster EXIT

echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(nproc) cores, Ray $("$PYTHON" -c 'import ray; print(ray.__version__)')"
echo '$ ray start --head --port '"$PORT"' --num-cpus 1 --include-dashboard=false --disable-usage-stats --temp-dir '"$TEMP"
"$RAY" start --head --port "$PORT" --num-cpus 1 --include-dashboard=false \
    --disable-usage-stats --temp-dir "$TEMP" > "$OUT/head.log" 2>&1
HEAD=$(grep -o "ray start --address='[^']*'" "$OUT/head.log" | head -1 | cut -d"'" -f2)
echo "\$ ray start --address='$HEAD' --num-cpus 1"
"$RAY" start --address="$HEAD" --num-cpus 1 --disable-usage-stats > "$OUT/node.log" 2>&1
export RAY_ADDRESS=$HEAD
"$PYTHON" -c "
import ray
ray.init(log_to_driver=False)
print(f'{len([n for n in ray.nodes() if n[\"Alive\"]])} nodes, {ray.cluster_resources()[\"CPU\"]:.0f} CPUs')"

TIMEFORMAT='wall %R s, driver CPU %U+%S s'
for round in 1 2; do
    for backend in serial ray; do
        folder="$OUT/$backend-$round"
        ticks_now > "$OUT/ticks-before"
        : > "$OUT/ticks"
        watch_cpu "$OUT/ticks" & watcher=$!
        echo "\$ shapeform train --curriculum $HERE/square64-cut.toml --out $folder --backend $backend --quiet"
        { time PYTHONDONTWRITEBYTECODE= "$PYTHON" -m shapeform train --curriculum \
              "$HERE/square64-cut.toml" --out "$folder" --backend "$backend" --quiet ; } 2>&1
        kill "$watcher"; wait "$watcher" 2>/dev/null || true
        echo "cluster CPU $(cpu_seconds "$OUT/ticks-before" "$OUT/ticks") s; load average $(cut -d' ' -f1-3 /proc/loadavg)"
    done
done

echo "# the same numbers? (policy.npz byte for byte; history.csv but for wall_seconds)"
for run in ray-1 serial-2 ray-2; do
    cmp "$OUT/serial-1/01-slack4/policy.npz" "$OUT/$run/01-slack4/policy.npz" \
        && echo "policy.npz: serial-1 = $run"
    diff <(cut -d, -f1,3- "$OUT/serial-1/01-slack4/history.csv") \
         <(cut -d, -f1,3- "$OUT/$run/01-slack4/history.csv") \
        && echo "history.csv: serial-1 = $run"
done
