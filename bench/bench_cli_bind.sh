#!/bin/bash
# The bind through the command line, end to end (bench/run.sh, step "cli-bind"):
#   bench/bench_cli_bind.sh BUILD OUT.json [ROUNDS]
# Igea (134,345 vertices) bound by `cagedeform bind` in the bench's prism of
# 44 triangles and in its subdivision to 11,264 (bench_scale setup's fit),
# alternately, ROUNDS times (default 3) after one round not counted (on the
# 2-core virtual machine a first 2.9 GB written into fresh tmpfs pages took
# up to 2.9 s more than the next; the JSON keeps that round as
# "first_round").  Each round's end-to-end rate is n x (11,264 - 44) pairs
# over the difference of the two wall times, so that the fixed costs
# (reading the model, the device) cancel.  Beside it: the bind phase's own
# rate (the command's timing line) and a raw write of the same number of
# bytes into the same directory, since writing the 2.9 GB bind file is part
# of the end-to-end time; and, after the rounds, `cagedeform apply` of the
# file three times, its load (the read phase of its timing line: the file
# checked and its weights in memory, fresh pages faulted in included).  The
# files go to /dev/shm when it has room for two of them (a disk's speed is
# not what this measures), else to $TMPDIR.
# Writes OUT.json; prints a summary.
set -u
BUILD=${1:-build}
OUT=${2:-$BUILD/bench/raw/cli-bind.json}
ROUNDS=${3:-3}
cd "$(dirname "$0")/.." || exit 2
CLI=$BUILD/cagedeform
TOOL=$BUILD/bench_scale
DATA=${CD_BENCH_DATA:-../shared/data}
MODEL=$DATA/models/igea.obj
if [ ! -f "$MODEL" ]; then
    echo "bench_cli_bind: $MODEL not found (set CD_BENCH_DATA): skipped"
    echo '{"skipped": "no Igea model (models/igea.obj in the data directory)"}' > "$OUT"
    exit 0
fi
T=$(mktemp -d "${TMPDIR:-/tmp}/cd-cli-bind.XXXXXX") || exit 2
DIR=$T
if [ -d /dev/shm ] && [ -w /dev/shm ] && [ "$(df -Pk /dev/shm | awk 'NR == 2 { print $4 }')" -gt 7000000 ]; then
    DIR=$(mktemp -d /dev/shm/cd-cli-bind.XXXXXX) || exit 2
fi
trap 'rm -rf "$T" "$DIR"' EXIT
"$TOOL" setup "$T" "$MODEL" > /dev/null || exit 2
N=$(grep -c '^v ' "$MODEL")
now() { date +%s.%N; }
# bind CAGE LOG: one timed run (seconds on stdout), the command's output in LOG
bind() {
    local t0 rc
    rm -f "$DIR/model.cgb"
    t0=$(now)
    "$CLI" bind "$MODEL" "$1" -o "$DIR/model.cgb" > "$2" 2>&1
    rc=$?
    [ "$rc" = 0 ] || { echo "bench_cli_bind: cagedeform bind failed (exit $rc): $(tail -n 1 "$2")" >&2; exit 2; }
    awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.3f", b - a }'
}
T44="" TBIG="" PHASE="" WRITE="" RAW="" LOAD="" BYTES=0 FIRST=""
for r in $(seq 0 "$ROUNDS"); do
    if [ "$r" = 0 ]; then # not counted
        a=$(bind "$T/cage44.obj" "$T/small.log") || exit 2
        b=$(bind "$T/cage.obj" "$T/big.log") || exit 2
        FIRST="{\"seconds_44\": $a, \"seconds_11264\": $b}"
        continue
    fi
    T44="$T44${T44:+, }$(bind "$T/cage44.obj" "$T/small.log")" || exit 2
    TBIG="$TBIG${TBIG:+, }$(bind "$T/cage.obj" "$T/big.log")" || exit 2
    PHASE="$PHASE${PHASE:+, }$(sed -n 's/^bind [0-9.]* s (\([0-9.]*\) M pairs\/s).*/\1/p' "$T/big.log")"
    WRITE="$WRITE${WRITE:+, }$(sed -n 's/^bind .*; write \([0-9.]*\) s; total.*/\1/p' "$T/big.log")"
    BYTES=$(stat -c %s "$DIR/model.cgb")
    rm -f "$DIR/model.cgb"
    "$TOOL" write-rate "$BYTES" $((BYTES / 8388608 + 1)) "$DIR/raw.bin" "$T/raw.jsonl" > /dev/null || exit 2
    RAW="$RAW${RAW:+, }$(tail -n 1 "$T/raw.jsonl" | sed 's/.*"seconds": \([0-9.]*\),.*/\1/')"
done
# apply's load, after the rounds (its 3 GB of weights, faulted in and freed,
# would slow the next round's fresh pages): 3 loads of one more bind's file
bind "$T/cage.obj" "$T/big.log" > /dev/null || exit 2
for r in 1 2 3; do
    "$CLI" apply "$DIR/model.cgb" "$T/cage.obj" -o "$DIR/applied.obj" > "$T/apply.log" 2>&1 ||
        { echo "bench_cli_bind: cagedeform apply failed: $(tail -n 1 "$T/apply.log")" >&2; exit 2; }
    LOAD="$LOAD${LOAD:+, }$(sed -n 's/^set-up [0-9.]* s: read \([0-9.]*\),.*/\1/p' "$T/apply.log")"
    rm -f "$DIR/applied.obj"
done
rm -f "$DIR/model.cgb"
# medians: of the rounds' end-to-end rates, and of each list
awk -v n="$N" -v t44="$T44" -v tbig="$TBIG" -v phase="$PHASE" -v write="$WRITE" -v raw="$RAW" -v bytes="$BYTES" \
    -v load="$LOAD" -v dir="$DIR" -v rounds="$ROUNDS" -v first="$FIRST" -v out="$OUT" '
function median(s,   a, k, i, j, x) {
    k = split(s, a, /, */)
    for (i = 2; i <= k; i++) { x = a[i]; for (j = i - 1; j >= 1 && a[j] > x; j--) a[j + 1] = a[j]; a[j + 1] = x }
    return k % 2 ? a[(k + 1) / 2] : (a[k / 2] + a[k / 2 + 1]) / 2
}
BEGIN {
    split(t44, s, /, */); split(tbig, b, /, */)
    rates = ""
    for (i = 1; i <= rounds; i++)
        rates = rates (i > 1 ? ", " : "") sprintf("%.1f", n * (11264 - 44) / (b[i] - s[i]) / 1e6)
    e2e = median(rates); ph = median(phase); rw = median(raw); ld = median(load)
    sub(/^\/dev\/shm\/.*/, "/dev/shm", dir)
    printf "{\"model\": \"Igea\", \"points\": %d, \"cage_triangles\": [44, 11264], ", n > out
    printf "\"directory\": \"%s\", \"rounds\": %d, ", dir, rounds > out
    printf "\"seconds_44\": [%s], \"seconds_11264\": [%s], ", t44, tbig > out
    printf "\"end_to_end_mpairs_s\": [%s], \"bind_phase_mpairs_s\": [%s], ", rates, phase > out
    printf "\"write_s\": [%s], \"raw_write_s\": [%s], \"file_bytes\": %.0f, ", write, raw, bytes > out
    printf "\"median\": {\"end_to_end_mpairs_s\": %.1f, \"bind_phase_mpairs_s\": %.1f, ", e2e, ph > out
    printf "\"raw_write_s\": %.3f, \"raw_write_gb_s\": %.3f, ", rw, bytes / rw / 1e9 > out
    printf "\"apply_load_s\": %.3f, \"apply_load_gb_s\": %.3f}, ", ld, bytes / ld / 1e9 > out
    printf "\"apply_load_s\": [%s], ", load > out
    printf "\"first_round\": %s, \"target_mpairs_s\": 400}\n", first > out
    printf "cagedeform bind, Igea (%d points), 11,264 minus 44 triangles, into %s: ", n, dir
    printf "%.0f M pairs/s end to end (rounds: %s; target 400); bind phase %.0f M pairs/s; ", e2e, rates, ph
    printf "the %.2f GB file written alone: %.2f s (%.2f GB/s); ", bytes / 1e9, rw, bytes / rw / 1e9
    printf "loaded by cagedeform apply in %.2f s (%.2f GB/s)\n", ld, bytes / ld / 1e9
}'
