#!/bin/bash
# End-to-end throughput of `cagedeform animate`, I/O included.
#
#   bash bench/bench_animate.sh [BUILD] [DIR] [PC2_FRAMES] [OBJ_FRAMES]
#
# Model: `cagedeform demo`'s tube (100,402 vertices, 200,800 triangles).
# Cage: a 44-triangle box cage (6 square rings, 24 vertices) generated here.
# Scene: 12 handles (3 rings) keyed over the whole shot, Laplacian solver.
# Outputs go to DIR (default /tmp; also run it with /dev/shm for memory).
#
# Measured in the same run, on the same DIR:
#   raw    the same number of bytes written with dd (one frame per write,
#          then fsync, as animate syncs the PC2 before renaming it)
#   pc2    animate to one PC2, whole command (load, bind, frames, sync)
#          and the frame loop alone (animate's own summary)
#   obj    animate to an OBJ sequence (cd_mesh_save_obj, every file synced)
# Each is run twice, alternating, after a sync and a pause (a virtual disk
# varies a lot from run to run); both runs are printed, the summary has means.
BUILD=${1:-build}
DIR=${2:-/tmp}
PF=${3:-1000}
OF=${4:-60}
cd "$(dirname "$0")/.." || exit 2
CLI=$PWD/$BUILD/cagedeform
[ -x "$CLI" ] || { echo "build $CLI first (make $BUILD/cagedeform)" >&2; exit 2; }
W=$(mktemp -d "$DIR/cagedeform-bench-XXXXXX") || exit 2
trap 'rm -rf "$W"' EXIT
now() { date +%s.%N; }
fps() { awk -v n="$1" -v a="$2" -v b="$3" 'BEGIN {printf "%.1f", n / (b - a)}'; }

"$CLI" demo -o "$W/demo" -q >/dev/null || exit 1
# 6 rings of 4 vertices along x: 24 vertices, 40 side + 4 cap triangles
awk 'BEGIN {
    for (i = 0; i < 6; i++) for (j = 0; j < 4; j++) {
        x = -2.12 + 4.24 * i / 5; y = (j == 0 || j == 3) ? -0.62 : 0.62; z = (j < 2) ? -0.62 : 0.62
        printf "v %.6f %.6f %.6f\n", x, y, z }
    for (i = 0; i < 5; i++) for (j = 0; j < 4; j++) {
        a = 4 * i + j + 1; b = 4 * i + (j + 1) % 4 + 1; c = a + 4; d = b + 4
        printf "f %d %d %d\nf %d %d %d\n", a, b, d, a, d, c }
    l = 1; r = 21
    printf "f %d %d %d\nf %d %d %d\nf %d %d %d\nf %d %d %d\n", l, l + 2, l + 1, l, l + 3, l + 2,
        r, r + 1, r + 2, r, r + 2, r + 3
}' > "$W/cage44.obj"
"$CLI" check "$W/cage44.obj" "$W/demo/model.obj" || exit 1

scene() { # FRAMES OUTPUTS
    cat <<EOF
{"fps": 24, "frames": $1, "cage": "cage44.obj", "models": [{"path": "demo/model.obj", "name": "tube"}],
 "groups": [
   {"vertices": [0, 1, 2, 3], "keys": [{"frame": 1, "translate": [0, 0, 0]},
     {"frame": $1, "translate": [0, -0.3, 0.2]}]},
   {"vertices": [12, 13, 14, 15], "interpolation": "smooth", "keys": [{"frame": 1, "scale": 1},
     {"frame": $1, "scale": [1, 1.3, 1.3]}]},
   {"vertices": [20, 21, 22, 23], "interpolation": "smooth", "keys": [{"frame": 1, "translate": [0, 0, 0]},
     {"frame": $1, "translate": [-0.5, 1.2, 0], "rotate": {"axis": [0, 0, 1], "angle": 60}}]}],
 "outputs": {$2}}
EOF
}
scene "$PF" '"pc2": "out/{model}.pc2"' > "$W/pc2.json"
scene "$OF" '"obj": "out/{model}_{frame:04}.obj"' > "$W/obj.json"
N=$(grep -c '^v ' "$W/demo/model.obj")
BYTES=$((N * 12))
echo "device: $("$CLI" devices | head -n 1)"
echo "model $N vertices, $(grep -c '^f ' "$W/demo/model.obj") triangles;" \
     "cage 24 vertices, 44 triangles; 12 handles; outputs in $DIR"

run_raw() {
    rm -f "$W/raw.bin"; sync; sleep 1
    local a b; a=$(now)
    dd if=/dev/zero of="$W/raw.bin" bs=$BYTES count="$PF" conv=fsync status=none || exit 1
    b=$(now); rm -f "$W/raw.bin"
    echo "raw write: $PF x $BYTES bytes + fsync:" \
         "$(awk -v a="$a" -v b="$b" 'BEGIN {printf "%.3f", b - a}') s = $(fps "$PF" "$a" "$b") frames/s"
    RAW="$RAW $(fps "$PF" "$a" "$b")"
}
run_anim() { # SCENE FRAMES LABEL EXTRA...
    local sc=$1 n=$2 label=$3; shift 3
    rm -rf "$W/out"; sync; sleep 1
    local a b; a=$(now)
    "$CLI" animate "$W/$sc" "$@" 2>"$W/err" || { cat "$W/err"; exit 1; }
    b=$(now)
    local loop; loop=$(grep -o '[0-9.]* frames/s' "$W/err" | tail -n 1)
    echo "$label: $n frames, whole command $(awk -v a="$a" -v b="$b" 'BEGIN {printf "%.3f", b - a}') s =" \
         "$(fps "$n" "$a" "$b") frames/s; frame loop $loop; $(grep -o 'evaluation [a-z]*' "$W/err" | tail -n 1)"
    LAST="$(fps "$n" "$a" "$b")"
}
RAW=""; PC2=""; DIRECT=""; OBJ=""
for rep in 1 2; do
    run_raw
    run_anim pc2.json "$PF" "pc2 (auto)"; PC2="$PC2 $LAST"
    run_anim pc2.json "$PF" "pc2 (--evaluation direct)" --evaluation direct; DIRECT="$DIRECT $LAST"
    run_anim obj.json "$OF" "obj"; OBJ="$OBJ $LAST"
done
mean() { echo "$1" | awk '{s = 0; for (i = 1; i <= NF; i++) s += $i; printf "%.1f", s / NF}'; }
r=$(mean "$RAW"); p=$(mean "$PC2"); q=$(mean "$DIRECT"); o=$(mean "$OBJ")
echo "summary ($DIR): raw write $r frames/s;" \
     "PC2 $p frames/s whole command (ratio $(awk -v a="$p" -v b="$r" 'BEGIN {printf "%.2f", a / b}'));" \
     "PC2 direct $q frames/s; OBJ $o frames/s"
