#!/bin/bash
# make test-farm: the Slurm scripts of examples/slurm on a real single-node
# Slurm (tests/farm_cluster.sh: munged, slurmctld, slurmd from Debian's
# slurm-wlm and munge, started here, stopped at the end).  The shipped
# 240-frame scene examples/scenes/farm.json on the demo geometry goes through
# submit.sh as a 4-task array plus the merge job; the merged cache must have
# the bytes of one local `animate` run.  Then one chunk is made to fail and
# another one's job script is killed: the report names the chunks, their
# frames, exit codes and logs, the merge job is cancelled without writing
# anything, and the printed rerun command (those chunks, then the merge) gives
# the same bytes.  A scene with OBJ frames goes through the merge as well.  Where Slurm cannot start the
# test says which daemon and why, and counts as skipped, never as passed.
# Ends with "N passed, N failed, N skipped".
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
CLI="$ROOT/$BUILD/cagedeform"
SUBMIT="$ROOT/examples/slurm/submit.sh"
WAIT_LIMIT=${FARM_WAIT_LIMIT:-240}   # seconds one shot may take on the test cluster
pass=0; fail=0; skip=0
ok()  { pass=$((pass+1)); }
bad() { fail=$((fail+1)); echo "  FAIL farm: $*" >&2; }
check() { local what=$1; shift; if "$@"; then ok; else bad "$what"; fi; }
# the daemons are stopped (and checked) before the last line
finish() {
    if [ "${#CLUSTER_PIDS[@]}" -gt 0 ]; then
        if cluster_stop; then ok; else bad "processes of the test cluster remained after the stop"; fi
    fi
    echo "$pass passed, $fail failed, $skip skipped"
    [ "$fail" = 0 ]
    exit
}
skip_all() { skip=$((skip+1)); echo "  SKIP farm: $*" >&2; finish; }

echo "farm tests (Slurm)"
[ -x "$CLI" ] || { bad "no $CLI (run make first)"; finish; }
missing=""
for c in munged munge unmunge slurmctld slurmd sbatch squeue scontrol scancel sinfo; do
    command -v "$c" >/dev/null 2>&1 || missing="$missing $c"
done
[ -z "$missing" ] || skip_all "not installed:$missing (make farm-deps installs slurm-wlm and munge, as root)"
[ "$(id -u)" = 0 ] || skip_all "slurmd must run as root to start jobs; run make test-farm as root"

# run inside a Slurm job, or with sbatch/squeue defaults set, the test must not hand those to its own cluster
for v in $(compgen -e); do
    case $v in SLURM_*|SBATCH_*|SQUEUE_*|SINFO_*|SALLOC_*|SRUN_*|SCANCEL_*) unset "$v" ;; esac
done
FARM_DIR=$(mktemp -d /tmp/cagedeform-farm.XXXXXX) || { bad "mktemp"; finish; }
chmod 755 "$FARM_DIR"   # munged wants its socket folder reachable by everyone
T=$FARM_DIR/work
mkdir -p "$T"
# shellcheck source=tests/farm_cluster.sh
. "$ROOT/tests/farm_cluster.sh"
# FARM_KEEP=1 keeps the folder (reports, logs, slurm.conf) for a look after a failure
cleanup() { cluster_stop; if [ "${FARM_KEEP:-0}" = 1 ]; then echo "  kept $FARM_DIR" >&2; else rm -rf "$FARM_DIR"; fi; }
trap cleanup EXIT
trap 'exit 130' INT TERM HUP

# the shipped scene, on the demo geometry it names (../../demo_out)
mkdir -p "$T/shot/examples/scenes"
cp "$ROOT/examples/scenes/farm.json" "$T/shot/examples/scenes/"
"$CLI" demo -o "$T/shot/demo_out" -q > "$T/demo.txt" 2>&1 || { bad "demo: $(tail -n 3 "$T/demo.txt")"; finish; }
SCENE=$T/shot/examples/scenes/farm.json
"$CLI" animate "$SCENE" -o "$T/local" -q 2> "$T/local.txt" ||
    { bad "local animate: $(tail -n 3 "$T/local.txt")"; finish; }
LOCAL=$T/local/farm/tube.pc2
check "local run has 240 samples" grep -q ' 240 samples' <("$CLI" pc2-info "$LOCAL")

# usage errors need no cluster
expect_exit() { # CODE PATTERN command...
    local code=$1 pattern=$2 rc; shift 2
    "$@" > "$T/usage.txt" 2>&1; rc=$?
    [ "$rc" = "$code" ] && grep -qE -- "$pattern" "$T/usage.txt" && ok ||
        bad "$* -> exit $rc (expected $code, '$pattern'): $(head -c 300 "$T/usage.txt")"
}
expect_exit 2 "at most one chunk per frame" bash "$SUBMIT" --cagedeform "$CLI" "$SCENE" 1:3 4 "$T/u1"
expect_exit 2 "FIRST:LAST" bash "$SUBMIT" --cagedeform "$CLI" "$SCENE" 1-240 4 "$T/u1"
expect_exit 2 "cannot read the scene" bash "$SUBMIT" --cagedeform "$CLI" "$T/none.json" 1:240 4 "$T/u1"
expect_exit 2 "holds no shot" bash "$SUBMIT" --rerun 2 "$T/u1"
check "usage errors submit nothing" [ ! -e "$T/u1" ]

if ! cluster_start; then
    echo "$CLUSTER_WHY" >&2
    skip_all "Slurm could not start on this machine: ${CLUSTER_WHY%%$'\n'*}"
fi
echo "  test cluster up: $(sinfo -h -o '%P %D %c CPUs %m MB %T' | head -n 1)"

# run_shot OUT submit.sh arguments...: submits and waits (bounded); sets RC
run_shot() {
    local out=$1; shift
    timeout "$WAIT_LIMIT" bash "$SUBMIT" "$@" > "$out.txt" 2>&1; RC=$?
    if [ "$RC" = 124 ]; then
        bad "shot $out did not finish within $WAIT_LIMIT s: $(squeue 2>&1 | tail -n 5)"
        log_tail slurmctld "$FARM_DIR/log/slurmctld.log" >&2
    fi
}
job_state() { scontrol -o show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -n 1 | cut -d= -f2; }
no_temporaries() { [ -z "$(find "$1" \( -name '*.tmp.*' -o -name '*.partial.*' -o -name '*.old.*' \) -print -quit)" ]; }

# 1. four chunks and the merge; the merged cache equals the local run
O1=$T/out1
run_shot "$O1" --cagedeform "$CLI" --wait "$SCENE" 1:240 4 "$O1"
check "shot 1 exit 0: $(tail -n 5 "$O1.txt")" [ "$RC" = 0 ]
check "shot 1: merged cache equals one local run" cmp -s "$O1/farm/tube.pc2" "$LOCAL"
check "shot 1: report says complete" grep -q '^shot: complete' "$O1/REPORT"
for r in 1:60 61:120 121:180 181:240; do
    check "shot 1: a chunk did frames $r" grep -qE "^chunk [1-4]/4  frames $r +done" "$O1/REPORT"
done
array=$(awk 'NR == 1 {print $1}' "$O1/jobs")
tasks=$(cat "$O1"/chunks/*.status | sed -n 's/^JOB=//p' | sort | tr '\n' ' ')
check "shot 1: one array job of 4 tasks ($tasks)" [ "$tasks" = "${array}_1 ${array}_2 ${array}_3 ${array}_4 " ]
check "shot 1: merge job completed" [ "$(job_state "$(awk 'NR == 1 {print $2}' "$O1/jobs")")" = COMPLETED ]
check "shot 1: report job cancelled (nothing failed)" \
    [ "$(job_state "$(awk 'NR == 1 {print $3}' "$O1/jobs")")" = CANCELLED ]
check "shot 1: chunk logs" [ "$(ls "$O1"/logs/chunk-*.log | wc -l)" = 4 ]
check "shot 1: no temporaries" no_temporaries "$O1"
check "shot 1: chunks removed after the merge" [ -z "$(find "$O1/chunks" -mindepth 1 -type d)" ]
expect_exit 2 "already holds a shot" bash "$SUBMIT" --cagedeform "$CLI" "$SCENE" 1:240 4 "$O1"

# 2. chunk 2 (frames 61:120) fails, chunk 4's job script is killed: both reported, merge cancelled,
# nothing merged
cat > "$T/flaky" <<EOF
#!/bin/bash
if [ -e "$T/fail" ]; then
    case " \$* " in
        *" --frames 61:120 "*) echo "flaky: refusing frames 61:120 (injected failure)" >&2; exit 4 ;;
        # the job script itself dies (as on a lost node or an out-of-memory kill): no status written
        *" --frames 181:240 "*) echo "flaky: SIGKILL to the job script" >&2; kill -KILL \$PPID; exit 9 ;;
    esac
fi
exec "$CLI" "\$@"
EOF
chmod +x "$T/flaky"
touch "$T/fail"
O2=$T/out2
run_shot "$O2" --cagedeform "$T/flaky" --wait "$SCENE" 1:240 4 "$O2"
check "shot 2 exit 1: $(tail -n 5 "$O2.txt")" [ "$RC" = 1 ]
check "shot 2: no merged cache" [ ! -e "$O2/farm" ]
check "shot 2: merge job cancelled" [ "$(job_state "$(awk 'NR == 1 {print $2}' "$O2/jobs")")" = CANCELLED ]
merge_never_ran() { [ ! -e "$1/merge.status" ] && [ -z "$(ls "$1"/logs/merge.* 2>/dev/null)" ]; }
check "shot 2: merge never ran" merge_never_ran "$O2"
line=$(grep '^chunk 2/4' "$O2/REPORT")
check "shot 2: chunk 2 reported with frames, exit code: $line" \
    grep -qE '^chunk 2/4  frames 61:120 +FAILED +exit 4: ' <<< "$line"
log=$(grep -A 1 '^chunk 2/4' "$O2/REPORT" | sed -n 's/^    log \(.*\) (job [0-9_]*)$/\1/p')
if [ "$log" = "$(ls "$O2"/logs/chunk-2.job*.log)" ] && grep -q "flaky: refusing frames 61:120" "$log"; then ok
else bad "shot 2: the report names chunk 2's log ('$log') and it holds the error"; fi
check "shot 2: the report quotes the log" grep -q '| flaky: refusing frames 61:120' "$O2/REPORT"
line=$(grep '^chunk 4/4' "$O2/REPORT")
check "shot 2: chunk 4 (job script killed) reported as ended without a report: $line" \
    grep -qE '^chunk 4/4  frames 181:240 +FAILED +exit \?: the task ended without reporting \(JobState=FAILED' \
        <<< "$line"
check "shot 2: the other chunks done" [ "$(grep -cE '^chunk [13]/4  frames [0-9:]+ +done' "$O2/REPORT")" = 2 ]
bash "$SUBMIT" --status "$O2" > /dev/null; check "shot 2: --status exit 1" [ $? = 1 ]
rerun=$(sed -n 's/^rerun: //p' "$O2/REPORT")
check "shot 2: rerun command: $rerun" [ "$rerun" = "$SUBMIT --rerun 2,4 $O2" ]
check "shot 2: no temporaries" no_temporaries "$O2"

# 3. the printed rerun (chunks 2 and 4, then the merge) completes the shot
rm -f "$T/fail"
read -r -a cmd <<< "$rerun"
run_shot "$O2" --wait "${cmd[@]:1}"
check "rerun exit 0: $(tail -n 5 "$O2.txt")" [ "$RC" = 0 ]
check "rerun: merged cache equals one local run" cmp -s "$O2/farm/tube.pc2" "$LOCAL"
check "rerun: report says complete" grep -q '^shot: complete' "$O2/REPORT"
first=$(awk 'NR == 1 {print $1}' "$O2/jobs") second=$(awk 'NR == 2 {print $1}' "$O2/jobs")
tasks=$(cat "$O2"/chunks/*.status | sed -n 's/^JOB=//p' | sort -t_ -k2 | tr '\n' ' ')
check "rerun: only chunks 2 and 4 ran again ($tasks)" [ "$tasks" = "${first}_1 ${second}_2 ${first}_3 ${second}_4 " ]
check "rerun: no temporaries" no_temporaries "$O2"

# 4. a scene with OBJ frames and a cage cache too, 3 chunks kept: every file as from one local run
sed 's|"outputs": {"pc2": "farm/{model}.pc2"}|"outputs": {"pc2": "farm/{model}.pc2", "cage_pc2": "farm/cage.pc2", '\
'"obj": "seq/{model}_{frame:04}.obj"}|' "$SCENE" > "$T/shot/examples/scenes/objs.json"
"$CLI" animate "$T/shot/examples/scenes/objs.json" --frames 1:7 -o "$T/local3" -q 2> "$T/local3.txt" ||
    bad "local animate of objs.json: $(tail -n 3 "$T/local3.txt")"
O3=$T/out3
run_shot "$O3" --cagedeform "$CLI" --keep-chunks --max-running 2 --wait "$T/shot/examples/scenes/objs.json" 1:7 3 "$O3"
check "shot 3 exit 0: $(tail -n 5 "$O3.txt")" [ "$RC" = 0 ]
check "shot 3: 7 OBJ frames, 2 caches" [ "$(cd "$T/local3" && find . -type f | wc -l)" = 9 ]
same_tree() { # A B: the same files with the same bytes (B may hold more)
    local f
    while IFS= read -r f; do cmp -s "$1/$f" "$2/$f" || return 1; done < <(cd "$1" && find . -type f)
}
check "shot 3: every output equals the local run" same_tree "$T/local3" "$O3"
check "shot 3: the chunks kept (--keep-chunks)" [ "$(find "$O3/chunks" -mindepth 1 -maxdepth 1 -type d | wc -l)" = 3 ]
check "shot 3: array throttled to 2 (--max-running)" grep -q 'chunks 1,2,3, at most 2 at once' "$O3.txt"
check "shot 3: no temporaries" no_temporaries "$O3"

finish
