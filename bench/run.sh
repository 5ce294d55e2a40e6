#!/bin/bash
# The benchmark driver: bench/run.sh BUILD quick|full
#
# Runs, each as its own process (peak memory per process; PoCL reads
# POCL_MAX_PTHREAD_COUNT when OpenCL starts, so every thread count is a new
# process):
#   bench_limits  the machine, PoCL and the limits (read bandwidth, FMA peak)
#                 for every thread count, and again at the end
#   bench_core    one process per case (real models from ../shared/data or
#                 $CD_BENCH_DATA when present, generated stand-ins otherwise)
#   bench_paper   the paper's Table 1 at its sizes
#   bench_scaling threads, one process per thread count; and size
#   bench_peers   OpenBLAS sgemm on the same matrices, per thread count
#   bench_solver  the cage solver table (log only)
#   bench_cli_bind.sh  `cagedeform bind` end to end: Igea in 11,264 minus 44
#                 triangles, against a raw write of the bind file's bytes
#   bench_scale.sh  streamed evaluation and handle-space bindings at scale
#                 (full: the whole dragon, a 1M-vertex tube; quick: the cost
#                 of streaming on a subsample): BUILD/bench/scale.json, .md
# then bench_report: BUILD/bench/results.json, results.md (printed), (full
# runs) docs/benchmarks.md and the README's speed table (bench_headline), and
# gnuplot's PNG plots BUILD/bench/*.png when gnuplot is installed.
# Logs: BUILD/bench/logs/.  Exit status: 1 if any case produced a wrong
# result, 2 if a step failed to run, 0 otherwise; never because of a time.
# Environment: CD_BENCH_DATA=DIR (real models; "none": generated stand-ins),
# CD_BENCH_FAULT=1 (every binary fails its first check: tests the exit status).
set -u
BUILD=${1:-build}
MODE=${2:-quick}
case "$MODE" in quick|full) ;; *) echo "usage: bench/run.sh BUILD quick|full" >&2; exit 2 ;; esac
cd "$(dirname "$0")/.." || exit 2
ROOT=$PWD
OUT=$BUILD/bench
RAW=$OUT/raw
LOG=$OUT/logs
for b in bench_limits bench_core bench_paper bench_scaling bench_peers bench_report bench_headline bench_solver; do
    if [ ! -x "$BUILD/$b" ]; then echo "bench/run.sh: $BUILD/$b is missing: run make all first" >&2; exit 2; fi
done
rm -rf "$RAW" "$LOG"
rm -f "$OUT"/*.png "$OUT"/*.dat "$OUT"/results.json "$OUT"/results.md
mkdir -p "$RAW" "$LOG" || exit 2

NPROC=$(nproc 2>/dev/null || getconf _NPROCESSORS_ONLN)
THREADS="1"
k=2
while [ "$k" -lt "$NPROC" ]; do THREADS="$THREADS $k"; k=$((k * 2)); done
[ "$NPROC" -gt 1 ] && THREADS="$THREADS $NPROC"
if [ -z "${CD_BENCH_DATA:-}" ] && [ -f ../shared/data/README.md ]; then DATA="../shared/data"
elif [ -n "${CD_BENCH_DATA:-}" ] && [ "$CD_BENCH_DATA" != none ] && [ -f "$CD_BENCH_DATA/README.md" ]; then
    DATA=$CD_BENCH_DATA
else DATA=""; fi
load() { cut -d' ' -f1-3 /proc/loadavg 2>/dev/null; }
START=$(date +%s)
LOAD_START=$(load)
echo "cagedeform benchmarks, $MODE run: $NPROC cores, thread counts: $THREADS; load average $LOAD_START"
echo "real models: ${DATA:-none found (generated stand-ins; set CD_BENCH_DATA)}"
echo "logs in $LOG/"

STEPS=""
WRONG=0
FAILED=0
# step NAME COMMAND...: runs the command, its output into the log; one line here.
step() {
    local name=$1 t0 rc secs
    shift
    t0=$(date +%s.%N)
    "$@" >"$LOG/$name.log" 2>&1
    rc=$?
    secs=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
    grep -h "WRONG RESULT" "$LOG/$name.log" | sed 's/^/    /'
    if [ "$rc" = 0 ]; then
        printf '  %-28s %7ss\n' "$name" "$secs"
    elif [ "$rc" = 1 ]; then
        printf '  %-28s %7ss  WRONG RESULTS\n' "$name" "$secs"
        WRONG=$((WRONG + 1))
    else
        printf '  %-28s %7ss  FAILED (exit %s): %s\n' "$name" "$secs" "$rc" "$(tail -n 1 "$LOG/$name.log")"
        FAILED=$((FAILED + 1))
    fi
    STEPS="$STEPS${STEPS:+, }{\"name\": \"$name\", \"rc\": $rc, \"seconds\": $secs}"
}

for k in $THREADS; do
    step "limits-$k" env POCL_MAX_PTHREAD_COUNT="$k" OPENBLAS_NUM_THREADS="$k" "$BUILD/bench_limits" "$MODE" \
        "$RAW/limits-$k.json"
done
LIMITS=$RAW/limits-$NPROC.json
[ "$NPROC" = 1 ] && LIMITS=$RAW/limits-1.json
grep -h -E "^(machine|OpenCL|limits)" "$LOG/limits-$NPROC.log" 2>/dev/null | sed 's/^/    /'

CASES=$("$BUILD/bench_core" --list "$MODE")
i=0
for c in $CASES; do
    i=$((i + 1))
    # OpenBLAS single-threaded, as the command line runs it: its idle workers
    # spin after CHOLMOD's solves on the cores the next interpolation needs
    # (docs/embedding.md: solve + frame 20-26 ms with one thread, 26-40 with two)
    step "case-$c" env OPENBLAS_NUM_THREADS=1 "$BUILD/bench_core" "$MODE" --case "$c" \
        --json "$RAW/case-$(printf %02d $i)-$c.json" --limits "$LIMITS"
done
# the paper's Table 1 at its sizes (stand-ins of the paper's vertex and cage triangle counts)
step paper env OPENBLAS_NUM_THREADS=1 "$BUILD/bench_paper" "$MODE" "$RAW/paper.json"
step solver "$BUILD/bench_solver" $([ "$MODE" = quick ] && echo quick)
cp "$LOG/solver.log" "$OUT/solver.txt" 2>/dev/null

for k in $THREADS; do
    lim=$RAW/limits-$k.json
    step "threads-$k" env POCL_MAX_PTHREAD_COUNT="$k" OPENBLAS_NUM_THREADS="$k" "$BUILD/bench_scaling" threads "$MODE" \
        "$RAW/threads-$k.json" --limits "$lim"
    first=--first
    [ "$k" = "$NPROC" ] && first=""
    # OPENBLAS_THREAD_TIMEOUT=4: OpenBLAS's workers sleep as soon as an sgemm
    # ends (by default they spin ~0.1 s on sched_yield, taking a core from the
    # run of ours timed next); sgemm's own speed is the same
    step "peers-$k" env POCL_MAX_PTHREAD_COUNT="$k" OPENBLAS_NUM_THREADS="$k" OPENBLAS_THREAD_TIMEOUT=4 \
        "$BUILD/bench_peers" "$MODE" \
        "$RAW/peers-$k.json" --limits "$lim" $first
done
step size "$BUILD/bench_scaling" size "$MODE" "$RAW/size.json" --limits "$LIMITS"
step autocage "$BUILD/bench_autocage" quick
step animate bash bench/bench_animate.sh "$BUILD" "$OUT"
step scale bash bench/bench_scale.sh "$BUILD" "$OUT" "$MODE"
step cli-bind bash bench/bench_cli_bind.sh "$BUILD" "$RAW/cli-bind.json" $([ "$MODE" = full ] && echo 5 || echo 3)
step limits-end "$BUILD/bench_limits" "$MODE" "$RAW/limits-end.json"

SECS=$(( $(date +%s) - START ))
COMMIT=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
[ "$COMMIT" != unknown ] && ! git diff --quiet HEAD -- src kernels include bench 2>/dev/null &&
    COMMIT="$COMMIT+uncommitted changes"
cat >"$RAW/run.json" <<EOF
{"mode": "$MODE", "date": "$(date -u '+%Y-%m-%d %H:%M UTC')", "commit": "$COMMIT",
 "data": "real models from ${DATA:-nowhere: generated stand-ins}",
 "nproc": $NPROC, "threads": "$THREADS", "load_start": "$LOAD_START", "load_end": "$(load)", "seconds": $SECS,
 "steps": [$STEPS], "wrong_steps": $WRONG, "failed_steps": $FAILED, "wrong_results": 0}
EOF
echo
# a full run also rewrites the benchmark page docs/benchmarks.md (and its plots, below)
if [ "$MODE" = full ]; then "$BUILD/bench_report" "$OUT" docs/benchmarks.md bench/benchmarks_intro.md
else "$BUILD/bench_report" "$OUT"; fi
report_rc=$?
# and the README's headline table (bench/bench_headline.c), from the same results
if [ "$MODE" = full ] && [ "$report_rc" = 0 ]; then "$BUILD/bench_headline" "$OUT" README.md || report_rc=2; fi

if command -v gnuplot >/dev/null 2>&1; then
    (
        cd "$OUT" || exit 1
        gnuplot "$ROOT/bench/plots.gp" 2>"logs/gnuplot.log"
    ) && echo "plots: $OUT/size.png $OUT/cost.png $OUT/cores.png" || echo "plots failed: see $OUT/logs/gnuplot.log"
    if [ "$MODE" = full ] && [ -f "$OUT/cores.png" ]; then
        mkdir -p docs/bench && cp "$OUT"/{size,cost,cores}.png docs/bench/
    fi
else
    echo "gnuplot not installed (make bench-deps): no plots"
fi
echo "results: $OUT/results.json $OUT/results.md ($SECS s)"
if [ "$WRONG" -gt 0 ] || [ "$report_rc" = 1 ]; then
    echo "bench: SOME CASES PRODUCED WRONG RESULTS" >&2
    exit 1
fi
if [ "$FAILED" -gt 0 ]; then
    echo "bench: $FAILED step(s) failed to run" >&2
    exit 2
fi
exit 0
