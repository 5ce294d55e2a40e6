#!/bin/bash
# Scale benchmarks (issue 13): models whose dense weights do not fit the
# memory limit, evaluated streamed; handle-space bindings.
#   bench/bench_scale.sh BUILD OUTDIR quick|full
# full: the Stanford dragon (437,645 vertices) in the 11,264-triangle
#   subdivided prism: deform with a deformed cage; animate 240 frames to PC2
#   (Laplacian: affine responses computed streamed; with CD_BENCH_SCALE_ARAP=1
#   also ARAP, direct streamed, about 20 minutes);
#   the handle-space bind, then its 240 frames against the raw write rate
#   of the same bytes (measured in the same run); a generated 1M-vertex tube
#   in the same cage, deform.  Each under --memory-limit 1.5G (the tube
#   2G); peak memory is the child's getrusage ru_maxrss.
# quick and full: the cost of streaming against the dense path on the
#   dragon's 23k-vertex version (res3), whose weights fit: deform and a
#   240-frame ARAP animation, each dense and --streaming, wall time ratio.
# Writes OUTDIR/raw/scale.jsonl (one line per run), OUTDIR/scale.json and
# OUTDIR/scale.md.  Timings on a shared machine are noisy: compare the
# ratios measured in one run.
set -u
BUILD=${1:-build}
OUT=${2:-$BUILD/bench}
MODE=${3:-quick}
cd "$(dirname "$0")/.." || exit 2
case "$BUILD" in /*) B=$BUILD ;; *) B=$(pwd)/$BUILD ;; esac
CLI=$B/cagedeform
TOOL=$B/bench_scale
DATA=${CD_BENCH_DATA:-../shared/data}
DRAGON=$DATA/models/stanford_dragon_vrip.obj.gz
mkdir -p "$OUT/raw" || exit 2
R=$OUT/raw/scale.jsonl
rm -f "$R"
T=$(mktemp -d "${TMPDIR:-/tmp}/cd-scale.XXXXXX")
trap 'rm -rf "$T"' EXIT
if [ ! -f "$DRAGON" ]; then
    echo "bench_scale: $DRAGON not found (set CD_BENCH_DATA): skipped"
    echo '{"skipped": "no Stanford dragon"}' > "$OUT/scale.json"
    exit 0
fi
gunzip -c "$DRAGON" > "$T/dragon.obj" || exit 2
mkdir -p "$T/d" "$T/sub" "$T/tube"
cp "$T/dragon.obj" "$T/d/model.obj"
"$TOOL" setup "$T/d" "$T/d/model.obj" || exit 2
run() { "$TOOL" run "$1" "$R" -- "${@:2}"; }
fails=0

# the cost of streaming, on the dragon's 23k-vertex version, whose dense weights fit (x 5,634 cage vertices: 0.5 GB)
cp "$DATA/models/stanford_dragon_vrip_res3.obj" "$T/sub/model.obj" || exit 2
cp "$T/d/cage.obj" "$T/d/deformed.obj" "$T/d/scene_arap.json" "$T/sub/"
run sub-deform-dense "$CLI" deform "$T/sub/model.obj" "$T/sub/cage.obj" "$T/sub/deformed.obj" -o "$T/sub/a.obj" -q ||
    fails=$((fails + 1))
run sub-deform-streamed "$CLI" deform "$T/sub/model.obj" "$T/sub/cage.obj" "$T/sub/deformed.obj" -o "$T/sub/b.obj" \
    --streaming -q || fails=$((fails + 1))
cmp -s "$T/sub/a.obj" "$T/sub/b.obj" && echo "  streamed deform: the same bytes as dense" ||
    echo "  streamed deform differs from dense (float rounding at most: see tests/stream_tests.sh)"
run sub-animate-arap-dense "$CLI" animate "$T/sub/scene_arap.json" -o "$T/sub/ad" -q || fails=$((fails + 1))
run sub-animate-arap-streamed "$CLI" animate "$T/sub/scene_arap.json" -o "$T/sub/as" --streaming -q ||
    fails=$((fails + 1))

if [ "$MODE" = full ]; then
    run dragon-deform "$CLI" deform "$T/d/model.obj" "$T/d/cage.obj" "$T/d/deformed.obj" -o "$T/d/out.obj" \
        --memory-limit 1.5G -q || fails=$((fails + 1))
    run dragon-animate-240 "$CLI" animate "$T/d/scene.json" -o "$T/d/anim" --memory-limit 1.5G -q ||
        fails=$((fails + 1))
    rm -rf "$T/d/anim"
    if [ "${CD_BENCH_SCALE_ARAP:-0}" = 1 ]; then # 240 frame products of the whole dragon: about 20 minutes here
        run dragon-animate-240-arap "$CLI" animate "$T/d/scene_arap.json" -o "$T/d/arap" --memory-limit 1.5G -q ||
            fails=$((fails + 1))
        rm -rf "$T/d/arap"
    fi
    run dragon-bind-handles "$CLI" bind "$T/d/model.obj" "$T/d/cage.obj" --handles "$T/d/handles.txt" \
        -o "$T/d/h.cgb" --memory-limit 1.5G -q || fails=$((fails + 1))
    sed 's|{"name": "model", "path": "model.obj"}|{"name": "model", "bind": "h.cgb"}|' "$T/d/scene.json" \
        > "$T/d/posed.json"
    for k in 1 2 3; do # alternately, three times each: the summary takes the medians
        "$CLI" animate "$T/d/posed.json" -o "$T/d/posed" --memory-limit 1.5G > "$T/posed.log" 2>&1 ||
            fails=$((fails + 1))
        fps=$(sed -n 's/.*animate: 240 frames in \([0-9.]*\) s (\([0-9.]*\) frames\/s).*/\2/p' "$T/posed.log")
        secs=$(sed -n 's/.*animate: 240 frames in \([0-9.]*\) s.*/\1/p' "$T/posed.log")
        bytes=$(stat -c %s "$T/d/posed/out/model.pc2" 2>/dev/null || echo 0)
        printf '{"name": "dragon-handles-240-frames", "rc": 0, "seconds": %s, "frames_per_s": %s, "bytes": %s}\n' \
            "${secs:-0}" "${fps:-0}" "$bytes" >> "$R"
        rm -rf "$T/d/posed"
        "$TOOL" write-rate "$bytes" 240 "$T/d/raw.bin" "$R"
    done
    "$TOOL" tube 1000000 "$T/tube/model.obj" || exit 2
    "$TOOL" setup "$T/tube" "$T/tube/model.obj" > /dev/null || exit 2
    run tube-1M-deform "$CLI" deform "$T/tube/model.obj" "$T/tube/cage.obj" "$T/tube/deformed.obj" \
        -o "$T/tube/out.obj" \
        --memory-limit 2G -q || fails=$((fails + 1))
fi

# summary: JSON and Markdown, with the targets
"$TOOL" summary "$MODE" "$R" "$OUT/scale.json" "$OUT/scale.md" || exit 2
cat "$OUT/scale.md"
[ "$fails" = 0 ] || exit 2
exit 0
