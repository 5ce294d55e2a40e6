#!/bin/bash
#SBATCH --job-name=cagedeform-animate
#SBATCH --cpus-per-task=1
# One chunk of a shot, as one task of a Slurm job array (see docs/farm.md).
#
#   sbatch --array=1-N --output=OUT/logs/chunk-%a.job%A.log animate.sbatch OUT
#
# submit.sh writes OUT/farm.conf (scene, frames of every chunk, the cagedeform
# binary) and submits this script; task K renders the frames of chunk K with
# `cagedeform animate --frames A:B` into OUT/chunks/K.partial.JOB and renames
# that folder to OUT/chunks/K only when animate succeeded, so a chunk folder
# under its final name is always complete.  OUT/chunks/K.status says what
# happened (state, frames, exit code, log file), for `submit.sh --status` and
# the report job.  The exit code is animate's (3 bad input, 4 resource, 6
# interrupted; see `cagedeform --help`), so the merge job (afterok) does not
# run when any chunk failed.
set -u
OUT=${1:?usage: sbatch --array=1-N animate.sbatch OUTDIR (submit.sh does this)}
CONF="$OUT/farm.conf"
if [ ! -r "$CONF" ]; then echo "animate.sbatch: cannot read $CONF (submit with submit.sh)" >&2; exit 2; fi
# shellcheck source=/dev/null
. "$CONF"
chunk=${SLURM_ARRAY_TASK_ID:?animate.sbatch runs as a task of a job array (sbatch --array)}
job=${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-local}}
if [ "$chunk" -lt 1 ] || [ "$chunk" -gt "$CHUNKS" ]; then
    echo "animate.sbatch: array task $chunk: the shot has chunks 1 to $CHUNKS" >&2
    exit 2
fi
frames=${CHUNK_FRAMES[$chunk]}
name=$(printf "%0${CHUNK_DIGITS}d" "$chunk")
final="$OUT/chunks/$name"
partial="$OUT/chunks/$name.partial.$job"
log="$OUT/logs/chunk-$chunk.job$job.log"
started=$(date +%s)

# OUT/chunks/K.status: shell assignments, replaced atomically
write_status() { # STATE EXIT WHY
    local tmp="$OUT/chunks/$name.status.tmp.$$"
    {
        printf 'STATE=%q\nEXIT=%q\nWHY=%q\n' "$1" "$2" "$3"
        printf 'FRAMES=%q\nLOG=%q\nJOB=%q\nHOST=%q\n' "$frames" "$log" "${job}_$chunk" "$(uname -n)"
        printf 'SECONDS_TAKEN=%q\n' "$(($(date +%s) - started))"
    } > "$tmp" && mv -f "$tmp" "$OUT/chunks/$name.status"
}

# Slurm sends SIGTERM on scancel, at the time limit and on preemption: pass it
# to animate (which stops after the frames being written), record the chunk
# as failed and leave no partial folder behind.
child=
on_term() {
    [ -n "$child" ] && kill -TERM "$child" 2>/dev/null && wait "$child"
    rm -rf "$partial"
    write_status failed 143 "stopped by SIGTERM (scancel, time limit or preemption)"
    echo "chunk $chunk (frames $frames): stopped by SIGTERM" >&2
    exit 143
}
trap on_term TERM INT

# the task's share of the node, not every core (Slurm without task binding
# does not restrict the threads PoCL starts)
export POCL_MAX_PTHREAD_COUNT=${POCL_MAX_PTHREAD_COUNT:-${SLURM_CPUS_PER_TASK:-${SLURM_CPUS_ON_NODE:-1}}}

echo "chunk $chunk of $CHUNKS: frames $frames of $SCENE on $(uname -n), job ${job}_$chunk, $(date -u +%FT%TZ)"
write_status running "" ""
rm -rf "$partial"
"$CAGEDEFORM" animate "$SCENE" --frames "$frames" -o "$partial" "${ANIMATE_ARGS[@]}" &
child=$!
wait "$child"
rc=$?
child=
why=""
if [ "$rc" = 0 ] && [ -z "$(find "$partial" -type f -print -quit 2>/dev/null)" ]; then
    rc=3
    why="animate wrote nothing under -o (the scene's outputs must be relative paths)"
fi
if [ "$rc" != 0 ]; then
    rm -rf "$partial"
    write_status failed "$rc" "${why:-cagedeform animate exited with $rc}"
    echo "chunk $chunk (frames $frames) FAILED: ${why:-cagedeform animate exited with $rc}; log $log" >&2
    exit "$rc"
fi
# publish: an earlier result of this chunk is moved aside first (a folder
# cannot be renamed onto a non-empty one), then the new one takes its name
old=
if [ -e "$final" ]; then
    old="$OUT/chunks/$name.old.$job"
    rm -rf "$old" && mv "$final" "$old" || { write_status failed 4 "cannot move aside $final"; exit 4; }
fi
if ! mv "$partial" "$final"; then
    write_status failed 4 "cannot rename $partial to $final"
    exit 4
fi
[ -n "$old" ] && rm -rf "$old"
write_status "done" 0 ""
echo "chunk $chunk (frames $frames) done in $(($(date +%s) - started)) s"
