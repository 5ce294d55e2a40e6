#!/bin/bash
#SBATCH --job-name=cagedeform-merge
#SBATCH --cpus-per-task=1
# The last step of a shot (see docs/farm.md): after every chunk of the array
# succeeded (submit.sh submits this with --dependency=afterok:ARRAY), joins
# each point cache of the chunks with `cagedeform pc2-merge` into OUT (same
# relative path as in the scene's outputs) and moves the other files the
# chunks wrote (OBJ frames, named by frame number) to OUT.
#
#   sbatch --dependency=afterok:ARRAY merge.sbatch OUT
#   sbatch --dependency=afternotok:ARRAY merge.sbatch --report OUT
#
# Every final file appears whole or not at all (pc2-merge writes a temporary
# file and renames it; other files are linked or copied to a temporary name,
# then renamed).  A chunk that is not complete stops the merge before anything
# is written, naming the chunk.  --report (the job that runs when a chunk
# failed) writes the per-chunk report to OUT/REPORT and this job's log.
# The chunks are removed after a successful merge unless submit.sh had
# --keep-chunks.
set -u
report_only=0
if [ "${1:-}" = --report ]; then report_only=1; shift; fi
OUT=${1:?usage: sbatch merge.sbatch [--report] OUTDIR (submit.sh does this)}
CONF="$OUT/farm.conf"
if [ ! -r "$CONF" ]; then echo "merge.sbatch: cannot read $CONF (submit with submit.sh)" >&2; exit 2; fi
# shellcheck source=/dev/null
. "$CONF"
job=${SLURM_JOB_ID:-local}

# OUT/REPORT: what `submit.sh --status` says now, replaced atomically
write_report() {
    local tmp="$OUT/REPORT.tmp.$$"
    bash "$SCRIPTS/submit.sh" --status "$OUT" > "$tmp" 2>&1
    mv -f "$tmp" "$OUT/REPORT"
    cat "$OUT/REPORT"
}
write_merge_status() { # STATE EXIT WHY
    local tmp="$OUT/merge.status.tmp.$$"
    printf 'STATE=%q\nEXIT=%q\nWHY=%q\nJOB=%q\nLOG=%q\n' "$1" "$2" "$3" "$job" "$OUT/logs/merge.job$job.log" \
        > "$tmp" && mv -f "$tmp" "$OUT/merge.status"
}
fail() { # EXIT MESSAGE
    echo "merge: $2" >&2
    write_merge_status failed "$1" "$2"
    write_report
    exit "$1"
}

if [ "$report_only" = 1 ]; then
    echo "report: a chunk of $SCENE failed; the merge job is not run"
    write_report
    exit 0
fi

echo "merge: $CHUNKS chunks of $SCENE (frames $FIRST:$LAST) into $OUT, job $job, $(date -u +%FT%TZ)"
write_merge_status running "" ""
dirs=()
for ((k = 1; k <= CHUNKS; k++)); do
    d="$OUT/chunks/$(printf "%0${CHUNK_DIGITS}d" "$k")"
    [ -d "$d" ] || fail 3 "chunk $k (frames ${CHUNK_FRAMES[$k]}) is not complete ($d is missing)"
    dirs+=("$d")
done

# the files of chunk 1, relative to its folder; every chunk must have the same point caches
mapfile -t caches < <(cd "${dirs[0]}" && find . -type f -name '*.pc2' | sed 's|^\./||' | LC_ALL=C sort)
for ((k = 2; k <= CHUNKS; k++)); do
    mapfile -t other < <(cd "${dirs[k-1]}" && find . -type f -name '*.pc2' | sed 's|^\./||' | LC_ALL=C sort)
    [ "${other[*]}" = "${caches[*]}" ] ||
        fail 3 "chunk $k wrote the point caches '${other[*]}', chunk 1 wrote '${caches[*]}'"
done

# other files (OBJ frames): each name must come from one chunk only
others=()
for d in "${dirs[@]}"; do
    while IFS= read -r -d '' f; do others+=("$f"); done < <(find "$d" -type f ! -name '*.pc2' -print0)
done
dup=$(for f in "${others[@]}"; do echo "${f#"$OUT"/chunks/*/}"; done | LC_ALL=C sort | uniq -d | head -n 1)
[ -z "$dup" ] || fail 3 "more than one chunk wrote $dup (a file without a frame number in its name)"

for rel in "${caches[@]}"; do
    parts=()
    for d in "${dirs[@]}"; do parts+=("$d/$rel"); done
    mkdir -p "$(dirname "$OUT/$rel")" || fail 4 "cannot create the folder of $OUT/$rel"
    "$CAGEDEFORM" pc2-merge "$OUT/$rel" "${parts[@]}" || fail $? "pc2-merge $OUT/$rel failed"
done
for f in "${others[@]}"; do
    dest="$OUT/${f#"$OUT"/chunks/*/}"
    mkdir -p "$(dirname "$dest")" || fail 4 "cannot create the folder of $dest"
    tmp="$dest.tmp.$job"
    ln -f "$f" "$tmp" 2>/dev/null || cp -p "$f" "$tmp" || fail 4 "cannot copy $f to $tmp"
    mv -f "$tmp" "$dest" || fail 4 "cannot rename $tmp to $dest"
done

write_merge_status "done" 0 ""
if [ "${KEEP_CHUNKS:-0}" != 1 ]; then
    for d in "${dirs[@]}"; do rm -rf "$d"; done
fi
# what killed tasks (SIGKILL, a lost node) could not clean up
rm -rf "$OUT"/chunks/*.partial.* "$OUT"/chunks/*.old.*
echo "merge: done in ${SECONDS} s"
write_report
