#!/bin/bash
# shellcheck disable=SC1090,SC1091  # farm.conf and the status files are written by these scripts
# Splits a cagedeform shot over a Slurm cluster (see docs/farm.md).
#
#   submit.sh [options] SCENE.json FIRST:LAST CHUNKS OUTDIR [sbatch options...]
#   submit.sh --rerun CHUNK[,CHUNK...] [--wait] OUTDIR [sbatch options...]
#   submit.sh --merge [--wait] OUTDIR [sbatch options...]
#   submit.sh --status OUTDIR
#
# Submits a job array of CHUNKS tasks (animate.sbatch: task K runs
# `cagedeform animate --frames` over the K-th part of FIRST:LAST), a merge job
# (merge.sbatch, --dependency=afterok on the array: pc2-merge of every point
# cache into OUTDIR) and a report job (--dependency=afternotok: a chunk failed;
# writes OUTDIR/REPORT with the failed chunks, their frames, exit codes, logs
# and the command to rerun them).  The job that does not apply is cancelled
# by Slurm (--kill-on-invalid-dep=yes).  sbatch options after OUTDIR (for
# example --partition=render --time=1:00:00 --mem=8G) go to every job and are
# kept for --rerun and --merge.
#
# options:
#   --cagedeform PATH   the binary the jobs run (default: $CAGEDEFORM, else
#                       cagedeform on PATH); must be reachable on the nodes
#   --animate-arg ARG   one more option for animate (repeatable), e.g.
#                       --animate-arg --evaluation --animate-arg direct
#   --max-running N     at most N chunks at once (sbatch --array=...%N)
#   --keep-chunks       keep OUTDIR/chunks after the merge
#   --force             reuse an OUTDIR that holds another shot (clears its chunks)
#   --wait              wait until the merge (or the report) job has ended,
#                       print --status and exit with its code
# exit codes (--status, --wait): 0 merged, 1 a chunk or the merge failed (the
# report says what to rerun), 2 usage, 3 still queued or running, 4 a
# submission failed.
set -u
SCRIPTS=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
SELF="$SCRIPTS/$(basename "${BASH_SOURCE[0]}")"
usage() {
    [ -n "${1:-}" ] && echo "submit.sh: $1" >&2
    grep '^#   submit.sh' "$SELF" | sed 's/^# */usage: /' >&2
    exit 2
}
die() { echo "submit.sh: $2" >&2; exit "$1"; }
absolute() { case $1 in /*) printf '%s' "$1" ;; *) printf '%s/%s' "$(pwd)" "$1" ;; esac; }

mode=submit rerun_list="" wait=0 keep=0 force=0 max_running="" cagedeform=${CAGEDEFORM:-} animate_args=()
while [ $# -gt 0 ]; do
    case $1 in
        --rerun) [ $# -ge 2 ] || usage "--rerun needs CHUNK[,CHUNK...]"; mode=rerun; rerun_list=$2; shift 2 ;;
        --merge) mode=merge; shift ;;
        --status) mode=status; shift ;;
        --wait) wait=1; shift ;;
        --keep-chunks) keep=1; shift ;;
        --max-running) [[ ${2:-} =~ ^[1-9][0-9]*$ ]] || usage "--max-running needs a number of at least 1"
            max_running=$2; shift 2 ;;
        --force) force=1; shift ;;
        --cagedeform) [ $# -ge 2 ] || usage "--cagedeform needs PATH"; cagedeform=$2; shift 2 ;;
        --animate-arg) [ $# -ge 2 ] || usage "--animate-arg needs ARG"; animate_args+=("$2"); shift 2 ;;
        -h|--help) sed -n '3,/^set -u/p' "$SELF" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        --) shift; break ;;
        -*) usage "unknown option $1 (sbatch options go after OUTDIR)" ;;
        *) break ;;
    esac
done

# ---- per-chunk report -------------------------------------------------------

# the state of one array task in the queue ("" when Slurm no longer lists it)
queue_state() { squeue -h -j "$1" -o %T 2>/dev/null | head -n 1; }

# prints the report; returns 0 merged, 1 failed, 3 in progress
status_report() {
    local out=$1 k failed=() st
    . "$out/farm.conf" || die 2 "cannot read $out/farm.conf"
    echo "shot $SCENE, frames $FIRST:$LAST in $CHUNKS chunks, output $out"
    for ((k = 1; k <= CHUNKS; k++)); do
        local f; f="$out/chunks/$(printf "%0${CHUNK_DIGITS}d" "$k").status"
        local STATE=missing EXIT="" WHY="" LOG="" JOB="" HOST="" SECONDS_TAKEN=""
        [ -r "$f" ] && . "$f"
        if [ "$STATE" = queued ] || [ "$STATE" = running ]; then
            st=$(queue_state "$JOB")
            if [ -z "$st" ] && command -v squeue >/dev/null 2>&1 && squeue -h -o %i >/dev/null 2>&1; then
                # what Slurm still knows of it (for MinJobAge after the end): state, exit code:signal
                local end; end=$(scontrol -o show job "$JOB" 2>/dev/null | grep -oE '(JobState|ExitCode)=[^ ]+' |
                    tr '\n' ' ' | sed 's/ $//')
                STATE=lost EXIT=${EXIT:-?}
                WHY="the task ended without reporting${end:+ ($end)}: killed, out of memory or a lost node"
            fi
        fi
        case $STATE in
            done) printf 'chunk %d/%d  frames %-11s done     job %s on %s, %s s\n' "$k" "$CHUNKS" \
                      "${CHUNK_FRAMES[$k]}" "$JOB" "$HOST" "$SECONDS_TAKEN" ;;
            queued|running)
                printf 'chunk %d/%d  frames %-11s %-8s job %s\n' "$k" "$CHUNKS" "${CHUNK_FRAMES[$k]}" "$STATE" "$JOB" ;;
            *) failed+=("$k")
                printf 'chunk %d/%d  frames %-11s FAILED   exit %s: %s\n    log %s (job %s)\n' "$k" "$CHUNKS" \
                    "${CHUNK_FRAMES[$k]}" "${EXIT:-?}" "${WHY:-never started}" "${LOG:-none}" "${JOB:-?}"
                [ -r "$LOG" ] && tail -n 4 "$LOG" | sed 's/^/    | /' ;;
        esac
    done
    local STATE="" EXIT="" WHY="" JOB="" LOG=""
    [ -r "$out/merge.status" ] && . "$out/merge.status"
    if [ ${#failed[@]} -gt 0 ]; then
        local list; list=$(IFS=,; echo "${failed[*]}")
        local word=chunk; [ ${#failed[@]} -gt 1 ] && word=chunks
        echo "merge: not run ($word ${list//,/, } failed)"
        echo "rerun: $SELF --rerun $list $out"
        echo "shot: FAILED"
        return 1
    fi
    case $STATE in
        done) echo "merge: done, job $JOB"
            find "$out" -path "$out/chunks" -prune -o -type f -name '*.pc2' -print | LC_ALL=C sort |
                while IFS= read -r p; do "$CAGEDEFORM" pc2-info "$p" | sed 's/^/  /'; done
            echo "shot: complete"; return 0 ;;
        failed) echo "merge: FAILED exit $EXIT: $WHY"; echo "    log $LOG (job $JOB)"
            echo "rerun: $SELF --merge $out"
            echo "shot: FAILED"; return 1 ;;
        running) echo "merge: running, job $JOB" ;;
        *)  local merge_job; merge_job=$(awk 'END {print $2}' "$out/jobs" 2>/dev/null)
            if [ -n "$merge_job" ] && [ -z "$(queue_state "$merge_job")" ] && squeue -h -o %i >/dev/null 2>&1; then
                echo "merge: never ran (job $merge_job is no longer queued)"
                echo "rerun: $SELF --merge $out"
                echo "shot: FAILED"; return 1
            fi
            echo "merge: queued${merge_job:+, job $merge_job}" ;;
    esac
    echo "shot: in progress"
    return 3
}

# ---- submission -------------------------------------------------------------

# sbatch --parsable prints JOBID or JOBID;CLUSTER
submit_job() { # sbatch arguments...
    local id
    id=$(sbatch --parsable "$@") || return 1
    printf '%s' "${id%%;*}"
}

# queued status files for the chunks of LIST (a Slurm --array list of single numbers)
mark_queued() { # OUT ARRAYJOB LIST
    local k
    for k in ${3//,/ }; do
        local f; f="$1/chunks/$(printf "%0${CHUNK_DIGITS}d" "$k").status"
        printf 'STATE=queued\nFRAMES=%q\nJOB=%q\nLOG=%q\n' "${CHUNK_FRAMES[$k]}" "${2}_$k" \
            "$1/logs/chunk-$k.job$2.log" > "$f.tmp.$$" && mv -f "$f.tmp.$$" "$f"
    done
}

# array job over LIST, then the merge (afterok) and the report (afternotok)
submit_chunks() { # OUT LIST sbatch options...
    local out=$1 list=$2 spec=$2 array merge report; shift 2
    [ "$list" = "$(seq -s, 1 "$CHUNKS")" ] && spec="1-$CHUNKS"
    [ -n "$max_running" ] && spec="$spec%$max_running"
    array=$(submit_job --array="$spec" --job-name="cd-chunk-$SHOT_NAME" --output="$out/logs/chunk-%a.job%A.log" \
        "${SBATCH_ARGS[@]}" "$@" "$SCRIPTS/animate.sbatch" "$out") ||
        die 4 "sbatch of the chunk array failed (nothing submitted; after a fix, submit again with --force or --rerun)"
    mark_queued "$out" "$array" "$list"
    rm -f "$out/merge.status"
    merge=$(submit_job --dependency="afterok:$array" --kill-on-invalid-dep=yes --job-name="cd-merge-$SHOT_NAME" \
        --output="$out/logs/merge.job%j.log" "${SBATCH_ARGS[@]}" "$@" "$SCRIPTS/merge.sbatch" "$out") ||
        { scancel "$array"; die 4 "sbatch of the merge job failed (chunk array $array cancelled)"; }
    report=$(submit_job --dependency="afternotok:$array" --kill-on-invalid-dep=yes --job-name="cd-report-$SHOT_NAME" \
        --output="$out/logs/report.job%j.log" "${SBATCH_ARGS[@]}" "$@" "$SCRIPTS/merge.sbatch" --report "$out") ||
        echo "submit.sh: sbatch of the report job failed; use $SELF --status $out" >&2
    echo "$array $merge ${report:-}" >> "$out/jobs"
    echo "submitted chunk array $array (chunks $list${max_running:+, at most $max_running at once})," \
        "merge job $merge (afterok:$array)${report:+, report job $report (afternotok:$array)}"
    local k
    for k in ${list//,/ }; do echo "  chunk $k: frames ${CHUNK_FRAMES[$k]}, log $out/logs/chunk-$k.job$array.log"; done
    echo "follow: squeue -j $array,$merge; $SELF --status $out"
    WAIT_JOBS="$merge${report:+,$report}"
}

# waits until the jobs of WAIT_JOBS are no longer pending or running
wait_jobs() {
    local bad=0 st
    while :; do
        st=$(squeue -h -j "$WAIT_JOBS" -t PENDING,RUNNING,CONFIGURING,COMPLETING,SUSPENDED,REQUEUED -o %i 2>&1)
        if [ $? != 0 ]; then
            # a job Slurm has already forgotten is done; anything else is retried a while
            case $st in *"Invalid job id"*) return 0 ;; esac
            bad=$((bad + 1))
            [ $bad -lt 30 ] || die 4 "squeue keeps failing: $st"
        elif [ -z "$st" ]; then
            return 0
        fi
        sleep 2
    done
}

# chunk numbers of a CHUNK[,CHUNK...] list, each within 1..CHUNKS
check_list() {
    local k
    [[ $1 =~ ^[0-9]+(,[0-9]+)*$ ]] || die 2 "--rerun needs chunk numbers separated by commas, not '$1'"
    for k in ${1//,/ }; do
        [ "$k" -ge 1 ] && [ "$k" -le "$CHUNKS" ] || die 2 "--rerun $1: the shot has chunks 1 to $CHUNKS"
    done
}

write_conf() { # OUT
    local f="$1/farm.conf" k
    {
        echo "# written by submit.sh; read by animate.sbatch, merge.sbatch and submit.sh --rerun/--merge/--status"
        printf 'SCENE=%q\nFIRST=%q\nLAST=%q\nCHUNKS=%q\nCHUNK_DIGITS=%q\n' "$SCENE" "$FIRST" "$LAST" "$CHUNKS" \
            "$CHUNK_DIGITS"
        printf 'CAGEDEFORM=%q\nSCRIPTS=%q\nKEEP_CHUNKS=%q\nSHOT_NAME=%q\n' "$CAGEDEFORM" "$SCRIPTS" "$KEEP_CHUNKS" \
            "$SHOT_NAME"
        printf 'CHUNK_FRAMES=()\n'
        for ((k = 1; k <= CHUNKS; k++)); do printf 'CHUNK_FRAMES[%d]=%q\n' "$k" "${CHUNK_FRAMES[$k]}"; done
        # (printf repeats its format once even without arguments: no empty word for an empty list)
        printf 'ANIMATE_ARGS=('; [ ${#ANIMATE_ARGS[@]} = 0 ] || printf ' %q' "${ANIMATE_ARGS[@]}"; printf ' )\n'
        printf 'SBATCH_ARGS=('; [ ${#SBATCH_ARGS[@]} = 0 ] || printf ' %q' "${SBATCH_ARGS[@]}"; printf ' )\n'
    } > "$f.tmp.$$" && mv -f "$f.tmp.$$" "$f" || die 4 "cannot write $f"
}

new_shot() { # SCENE FRAMES CHUNKS OUT sbatch options...
    [ $# -ge 4 ] || usage "expected SCENE.json FIRST:LAST CHUNKS OUTDIR"
    [ -r "$1" ] || die 2 "cannot read the scene $1"
    [[ $2 =~ ^([0-9]{1,9}):([0-9]{1,9})$ ]] || die 2 "FRAMES must be FIRST:LAST (scene frame numbers), not '$2'"
    FIRST=$((10#${BASH_REMATCH[1]})) LAST=$((10#${BASH_REMATCH[2]}))
    [ "$FIRST" -le "$LAST" ] || die 2 "frames $2: the first frame is after the last"
    [[ $3 =~ ^[0-9]+$ ]] && [ "$3" -ge 1 ] || die 2 "CHUNKS must be a number of at least 1, not '$3'"
    CHUNKS=$((10#$3))
    local n=$((LAST - FIRST + 1)) k
    [ "$CHUNKS" -le "$n" ] || die 2 "$CHUNKS chunks for $n frames: at most one chunk per frame"
    SCENE=$(absolute "$1")
    local out; out=$(absolute "$4")
    shift 4
    SBATCH_ARGS=("$@") ANIMATE_ARGS=("${animate_args[@]}") KEEP_CHUNKS=$keep
    SHOT_NAME=$(basename "$SCENE" .json)
    CHUNK_DIGITS=${#CHUNKS}; [ "$CHUNK_DIGITS" -ge 3 ] || CHUNK_DIGITS=3
    CHUNK_FRAMES=()
    # chunk K gets frames FIRST + floor((K-1) n / C) to FIRST + floor(K n / C) - 1: sizes differ by one at most
    for ((k = 1; k <= CHUNKS; k++)); do
        CHUNK_FRAMES[k]="$((FIRST + (k - 1) * n / CHUNKS)):$((FIRST + k * n / CHUNKS - 1))"
    done
    command -v sbatch >/dev/null 2>&1 || die 2 "no sbatch on PATH (run this on a Slurm submit host)"
    [ -n "$cagedeform" ] || cagedeform=$(command -v cagedeform) || die 2 "no cagedeform on PATH: give --cagedeform PATH"
    case $cagedeform in */*) CAGEDEFORM=$(absolute "$cagedeform") ;; *) CAGEDEFORM=$(command -v "$cagedeform") ;; esac
    [ -x "$CAGEDEFORM" ] || die 2 "$cagedeform is not an executable"
    if [ -e "$out/farm.conf" ]; then
        [ "$force" = 1 ] || die 2 "$out already holds a shot ($out/farm.conf): use --rerun, --merge or --status," \
            "another folder, or --force to start it again"
        rm -rf "$out/chunks" "$out/merge.status" "$out/REPORT"
    fi
    mkdir -p "$out/chunks" "$out/logs" || die 4 "cannot create $out"
    write_conf "$out"
    submit_chunks "$out" "$(seq -s, 1 "$CHUNKS")"
    OUT=$out
}

# ---- modes ------------------------------------------------------------------

case $mode in
    status)
        [ $# = 1 ] || usage "--status needs OUTDIR"
        out=$(absolute "$1")
        [ -r "$out/farm.conf" ] || die 2 "$out holds no shot (no farm.conf)"
        status_report "$out"
        exit $? ;;
    submit)
        new_shot "$@" ;;
    rerun|merge)
        [ $# -ge 1 ] || usage "--$mode needs OUTDIR"
        OUT=$(absolute "$1"); shift
        [ -r "$OUT/farm.conf" ] || die 2 "$OUT holds no shot (no farm.conf)"
        command -v sbatch >/dev/null 2>&1 || die 2 "no sbatch on PATH (run this on a Slurm submit host)"
        . "$OUT/farm.conf"
        if [ "$mode" = rerun ]; then
            check_list "$rerun_list"
            submit_chunks "$OUT" "$rerun_list" "$@"
        else
            rm -f "$OUT/merge.status"
            merge=$(submit_job --job-name="cd-merge-$SHOT_NAME" --output="$OUT/logs/merge.job%j.log" \
                "${SBATCH_ARGS[@]}" "$@" "$SCRIPTS/merge.sbatch" "$OUT") || die 4 "sbatch of the merge job failed"
            echo "- $merge -" >> "$OUT/jobs"
            echo "submitted merge job $merge; follow: $SELF --status $OUT"
            WAIT_JOBS=$merge
        fi ;;
esac
if [ "$wait" = 1 ]; then
    wait_jobs
    status_report "$OUT"
    exit $?
fi
exit 0
