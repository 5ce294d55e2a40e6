#!/bin/bash
# Command-line tests of animate / render / pc2-merge / pc2-info: PC2 header
# and size, PC2 frames equal `deform` with the written cages, OBJ sequences,
# split ranges merge to the same bytes, keyframes hit, several models follow
# one cage, malformed scenes fail with their JSON path and write nothing,
# interruption and failure midway.  Ends with "N passed, N failed".
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
CLI="$ROOT/$BUILD/cagedeform"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
pass=0; fail=0
ok()  { pass=$((pass+1)); }
bad() { fail=$((fail+1)); echo "  FAIL scene cli: $*" >&2; }
check() { local what=$1; shift; if "$@"; then ok; else bad "$what"; fi; }

# expect CODE PATTERN NOFILE -- command...: exit code, message (extended
# regex, stderr + stdout), and NOFILE (a path) must not exist afterwards
expect() {
    local code=$1 pattern=$2 nofile=$3; shift 4
    "$@" >"$T/stdout" 2>"$T/stderr"; local rc=$?
    if [ "$rc" != "$code" ]; then bad "$* -> exit $rc, expected $code: $(head -c 400 "$T/stderr")"; return 1; fi
    if [ -n "$pattern" ] && ! grep -qE -- "$pattern" "$T/stderr" "$T/stdout"; then
        bad "$* -> message lacks '$pattern': $(head -c 400 "$T/stderr")"; return 1
    fi
    if [ -n "$nofile" ] && [ -e "$nofile" ]; then bad "$* wrote $nofile"; return 1; fi
    ok
}

# numbers, one a line: the vertices of an OBJ / sample K (0-based) of a PC2
obj_coords() { grep '^v ' "$1" | awk '{print $2; print $3; print $4}'; }
pc2_int() { od -A n -t d4 -j "$2" -N 4 "$1" | tr -d ' '; }
pc2_float() { od -A n -t f4 -j "$2" -N 4 "$1" | tr -d ' '; }
pc2_sample() {
    local n; n=$(pc2_int "$1" 16)
    od -A n -v -t f4 -j $((32 + $2 * n * 12)) -N $((n * 12)) "$1" | tr -s ' ' '\n' | grep -v '^$'
}
# largest absolute difference of two number files (1e30 if the counts differ)
maxdiff() {
    awk 'NR==FNR {a[FNR]=$1; n=FNR; next} {if (!(FNR in a)) bad=1; d=a[FNR]-$1; if (d<0) d=-d; if (d>m) m=d; k=FNR}
         END {if (bad || k!=n) print 1e30; else print m+0}' "$1" "$2"
}
below() { awk -v a="$1" -v b="$2" 'BEGIN {exit !(a < b)}'; }

# A small open tube with texture coordinates, a group and a material.
gen_tube() {
    awk -v A="$2" -v L="$3" -v R="$4" 'BEGIN {
        pi = atan2(0, -1); print "mtllib tube.mtl"
        for (i = 0; i <= L; i++) { x = -1.9 + 3.8 * i / L
            for (j = 0; j < A; j++) { a = 2 * pi * j / A; r = R * (1 + 0.1 * sin(3 * a) * sin(5 * pi * i / L))
                printf "v %.6f %.6f %.6f\n", x, r * cos(a), r * sin(a) } }
        for (i = 0; i <= L; i++) for (j = 0; j <= A; j++) printf "vt %.6f %.6f\n", j / A, i / L
        print "g tube"; print "usemtl skin"
        for (i = 0; i < L; i++) for (j = 0; j < A; j++) {
            a = i * A + j + 1; b = i * A + (j + 1) % A + 1; c = a + A; d = b + A
            ta = i * (A + 1) + j + 1; tb = ta + 1; tc = ta + A + 1; td = tc + 1
            printf "f %d/%d %d/%d %d/%d %d/%d\n", a, ta, b, tb, d, td, c, tc } }' > "$1"
}

echo "scene cli tests"
expect 0 "" "" -- "$CLI" demo -o "$T/demo" -q
D=$T/demo
mkdir -p "$T/s"
gen_tube "$T/s/tube.obj" 16 30 0.4
awk '/^v / {printf "v %.6f %.6f %.6f\n", $2 * 0.8, $3 * 0.8, $4 * 0.8; next} {print}' "$D/cage.obj" > "$T/s/box.obj"
NT=$(grep -c '^v ' "$T/s/tube.obj"); NB=$(grep -c '^v ' "$T/s/box.obj")

cat > "$T/s/scene.json" <<'EOF'
{"fps": 24, "start": 1, "frames": 20, "cage": "../demo/cage.obj",
 "models": [{"path": "tube.obj"}, {"path": "box.obj"}],
 "groups": [
   {"name": "left", "vertices": [0, 1, 2, 3]},
   {"name": "right", "vertices": [32, 33, 34, 35], "interpolation": "smooth", "keys": [
     {"frame": 1, "translate": [0, 0, 0]},
     {"frame": 10, "translate": [0, 0.8, 0.2], "rotate": {"axis": [0, 0, 1], "angle": 40}},
     {"frame": 20, "translate": [-0.3, 1.5, 0], "rotate": {"axis": [0, 0, 1], "angle": 80}, "scale": 1.2}]},
   {"name": "middle", "vertices": [16, 17, 18, 19], "keys": [{"frame": 1, "scale": 1},
     {"frame": 20, "scale": [1, 1.4, 1.4]}]}],
 "outputs": {"pc2": "out/{model}.pc2", "obj": "out/{model}_{frame:03}.obj",
             "cage_obj": "out/cage_{frame}.obj", "cage_pc2": "out/cage.pc2"}}
EOF
S=$T/s/scene.json
expect 0 "evaluation affine" "" -- "$CLI" animate "$S"
O=$T/s/out

# PC2 header and size, exactly
P=$O/tube.pc2
printf 'POINTCACHE2\0' | cmp -s -n 12 - "$P" && ok || bad "PC2 signature"
check "PC2 version" [ "$(pc2_int "$P" 12)" = 1 ]
check "PC2 point count" [ "$(pc2_int "$P" 16)" = "$NT" ]
check "PC2 start frame" [ "$(pc2_float "$P" 20)" = 1 ]
check "PC2 sample rate" [ "$(pc2_float "$P" 24)" = 1 ]
check "PC2 sample count" [ "$(pc2_int "$P" 28)" = 20 ]
check "PC2 size" [ "$(stat -c %s "$P")" = $((32 + NT * 20 * 12)) ]
check "box PC2 size" [ "$(stat -c %s "$O/box.pc2")" = $((32 + NB * 20 * 12)) ]
check "cage PC2 size" [ "$(stat -c %s "$O/cage.pc2")" = $((32 + 36 * 20 * 12)) ]
expect 0 "20 samples, start frame 1, sample rate 1" "" -- "$CLI" pc2-info "$P"

# OBJ sequences: zero-padded names, texture coordinates, groups and materials kept
check "20 tube frames" [ "$(ls "$O"/tube_0[0-9][0-9].obj | wc -l)" = 20 ]
check "20 box frames" [ "$(ls "$O"/box_0[0-9][0-9].obj | wc -l)" = 20 ]
check "20 cage frames" [ -s "$O/cage_0001.obj" ] && [ -s "$O/cage_0020.obj" ]
check "texcoords kept" [ "$(grep -c '^vt ' "$O/tube_007.obj")" = "$(grep -c '^vt ' "$T/s/tube.obj")" ]
check "group and material kept" grep -q '^g tube' "$O/tube_007.obj"
check "usemtl kept" grep -q '^usemtl skin' "$O/tube_007.obj"
check "face texcoords kept" grep -qE '^f [0-9]+/[0-9]+ ' "$O/tube_007.obj"
ls "$O" | grep -q '\.tmp\.' && bad "temporary files left" || ok

# frame k of the PC2 is `deform` with frame k's written cage, for both models
for k in 1 7 20; do
    kk=$(printf %04d $k)
    for m in tube box; do
        "$CLI" deform "$T/s/$m.obj" "$D/cage.obj" "$O/cage_$kk.obj" -o "$T/d.obj" -q || bad "deform $m frame $k"
        obj_coords "$T/d.obj" > "$T/a.txt"; pc2_sample "$O/$m.pc2" $((k - 1)) > "$T/b.txt"
        d=$(maxdiff "$T/a.txt" "$T/b.txt")
        below "$d" 2e-6 && ok || bad "$m frame $k differs from deform by $d"
    done
done
# both models moved with the cage (frame 20 is far from the rest pose)
for m in tube box; do
    obj_coords "$T/s/$m.obj" > "$T/a.txt"; pc2_sample "$O/$m.pc2" 19 > "$T/b.txt"
    d=$(maxdiff "$T/a.txt" "$T/b.txt"); below 0.3 "$d" && ok || bad "$m did not follow the cage ($d)"
done
# the OBJ frame carries the PC2's numbers; the cage PC2 the written cages
obj_coords "$O/tube_007.obj" > "$T/a.txt"; pc2_sample "$P" 6 > "$T/b.txt"
d=$(maxdiff "$T/a.txt" "$T/b.txt"); below "$d" 1e-6 && ok || bad "OBJ frame 7 vs PC2 sample 6: $d"
obj_coords "$O/cage_0013.obj" > "$T/a.txt"; pc2_sample "$O/cage.pc2" 12 > "$T/b.txt"
d=$(maxdiff "$T/a.txt" "$T/b.txt"); below "$d" 1e-6 && ok || bad "cage OBJ 13 vs cage PC2: $d"

# the affine shortcut and direct evaluation agree
expect 0 "evaluation direct" "" -- "$CLI" animate "$S" --evaluation direct -o "$T/direct"
for k in 0 9 19; do
    pc2_sample "$P" $k > "$T/a.txt"; pc2_sample "$T/direct/out/tube.pc2" $k > "$T/b.txt"
    d=$(maxdiff "$T/a.txt" "$T/b.txt"); below "$d" 2e-6 && ok || bad "affine vs direct sample $k: $d"
done
cmp -s "$O/cage.pc2" "$T/direct/out/cage.pc2" && ok || bad "cage PC2 depends on the evaluation"

# split ranges merge to the same bytes as one run (affine, direct, ARAP)
sed 's/"groups"/"solver": {"method": "arap", "iterations": 4}, "groups"/' "$S" > "$T/s/arap.json"
split_check() { # SCENE EVAL FULLDIR
    local sc=$1 ev=$2 full=$3 r
    for r in 1:5 6:13 14:20; do
        "$CLI" animate "$sc" --evaluation "$ev" --frames $r -o "$T/part_${ev}_${r%%:*}" -q || bad "animate --frames $r"
    done
    for f in tube box cage; do
        rm -f "$T/merged.pc2"
        "$CLI" pc2-merge "$T/merged.pc2" "$T/part_${ev}_14/out/$f.pc2" "$T/part_${ev}_1/out/$f.pc2" \
            "$T/part_${ev}_6/out/$f.pc2" -q \
            || bad "pc2-merge $f"
        cmp -s "$T/merged.pc2" "$full/out/$f.pc2" && ok || bad "$sc ($ev): merged $f.pc2 differs from one run"
    done
    cmp -s "$T/part_${ev}_6/out/tube_010.obj" "$full/out/tube_010.obj" && ok || bad "$sc ($ev): OBJ frame 10 differs"
    rm -rf "$T"/part_*
}
split_check "$S" affine "$T/s"
split_check "$S" direct "$T/direct"
expect 0 "" "" -- "$CLI" animate "$T/s/arap.json" -o "$T/arap" -q
split_check "$T/s/arap.json" direct "$T/arap"
cmp -s "$T/arap/out/cage.pc2" "$O/cage.pc2" && bad "ARAP cages equal the Laplacian ones" || ok

# keyframes are hit: with exact handles the cage vertices sit on the key targets
cat > "$T/s/keys.json" <<'EOF'
{"frames": 20, "cage": "../demo/cage.obj", "models": ["tube.obj"], "solver": {"exact": true},
 "groups": [{"vertices": [0, 1, 2, 3]},
            {"vertices": [32, 33, 34, 35], "interpolation": "smooth", "keys": [
              {"frame": 1, "translate": [0, 0, 0]}, {"frame": 10, "translate": [0.25, 0.5, -0.125]},
              {"frame": 20, "translate": [0.5, 0, 0]}]}],
 "outputs": {"cage_obj": "k/cage_{frame:2}.obj"}}
EOF
expect 0 "" "" -- "$CLI" animate "$T/s/keys.json" -q
for k in 10 20; do
    [ $k = 10 ] && tr="0.25 0.5 -0.125" || tr="0.5 0 0"
    grep '^v ' "$D/cage.obj" | sed -n '33,36p' |
        awk -v t="$tr" '{split(t, d, " "); print $2 + d[1]; print $3 + d[2]; print $4 + d[3]}' > "$T/a.txt"
    grep '^v ' "$T/s/k/cage_$k.obj" | sed -n '33,36p' | awk '{print $2; print $3; print $4}' > "$T/b.txt"
    d=$(maxdiff "$T/a.txt" "$T/b.txt"); below "$d" 1e-12 && ok || bad "key frame $k missed by $d"
done
grep '^v ' "$D/cage.obj" | sed -n '1,4p' > "$T/a.txt"; grep '^v ' "$T/s/k/cage_07.obj" | sed -n '1,4p' > "$T/b.txt"
cmp -s "$T/a.txt" "$T/b.txt" && ok || bad "a group without keys moved"

# a bind file gives the same bytes as binding at run time; a bind file alone is enough
expect 0 "" "" -- "$CLI" bind "$T/s/tube.obj" "$D/cage.obj" -o "$T/s/tube.cgb" -q
models='{"path": "tube.obj"}, {"path": "box.obj"}'
bound_models='{"path": "tube.obj", "bind": "tube.cgb"}, {"bind": "tube.cgb", "name": "box"}'
sed "s|$models|$bound_models|" "$S" > "$T/s/bound.json"
expect 0 "" "" -- "$CLI" animate "$T/s/bound.json" -o "$T/bound" -q
cmp -s "$T/bound/out/tube.pc2" "$P" && ok || bad "bind file output differs"
cmp -s "$T/bound/out/box.pc2" "$P" && ok || bad "bind-file-only model differs"
check "bind-file-only OBJ" [ "$(grep -c '^v ' "$T/bound/out/box_003.obj")" = "$NT" ]

# malformed scenes: exit code, the JSON path, nothing written
mk_bad() { sed "$1" "$S" > "$T/s/bad.json"; }
B=$T/s/bad.json
mk_bad 's/"fps": 24/"fsp": 24/'
expect 3 "bad.json: unknown key \"fsp\" \(did you mean \"fps\"" "$T/s/out2" -- "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/"rotate": {"axis": \[0, 0, 1\], "angle": 40}/"rotate": [0, 40]/'
expect 3 "bad.json: groups\[1\]\.keys\[1\]\.rotate: expected an array of 3 numbers" "$T/s/out2" -- \
    "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/"scale": 1}/"scale": "big"}/'
expect 3 "groups\[2\]\.keys\[0\]\.scale: expected a number or an array of 3 numbers, found a string" "$T/s/out2" -- \
    "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/\[16, 17, 18, 19\]/[16, 17, 18, 36]/'
expect 3 "groups\[2\]\.vertices\[3\]: cage vertex 36 is out of range \(the cage has vertices 0 to 35\)" "$T/s/out2" -- \
    "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/\[16, 17, 18, 19\]/[16, 17, 18, 3]/'
expect 3 "groups\[2\]\.vertices\[3\]: cage vertex 3 is already in groups\[0\]" "$T/s/out2" -- \
    "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/"box.obj"/"no-such.obj"/'
expect 4 "bad.json: models\[1\]\.path: cannot read .*no-such.obj: No such file" "$T/s/out2" -- \
    "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's|../demo/cage.obj|no-cage.obj|'
expect 4 "bad.json: cage: cannot read .*no-cage.obj" "$T/s/out2" -- "$CLI" animate "$B" -o "$T/s/out2"
echo "not an obj file" > "$T/s/junk.obj"
mk_bad 's/"box.obj"/"junk.obj"/'
expect 3 "bad.json: models\[1\]\.path: .*junk.obj" "$T/s/out2" -- "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/"start": 1,/"start": 1,,/'
expect 3 "bad.json:1:[0-9]+: JSON syntax error" "$T/s/out2" -- "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/{model}_{frame:03}/{model}_{franme}/'
expect 3 "outputs\.obj: unknown placeholder \"\{franme\}\"" "$T/s/out2" -- "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's|out/{model}.pc2|out/all.pc2|'
expect 3 "outputs\.pc2: \"out/all.pc2\" needs \{model\}: the scene has 2 models" "$T/s/out2" -- \
    "$CLI" animate "$B" -o "$T/s/out2"
"$CLI" bind "$T/s/tube.obj" "$T/s/box.obj" -o "$T/s/other.cgb" -q 2>/dev/null || bad "bind to another cage"
mk_bad 's|{"path": "tube.obj"}|{"path": "tube.obj", "bind": "other.cgb"}|'
expect 3 "bad.json: models\[0\]\.bind: .*other.cgb was bound to (another|a different) cage" "$T/s/out2" -- \
    "$CLI" animate "$B" -o "$T/s/out2"
mk_bad 's/"outputs": {/"outputs": {"stl": "x", /'
expect 3 "outputs: unknown key \"stl\"" "$T/s/out2" -- "$CLI" animate "$B" -o "$T/s/out2"
expect 3 "outputs: unknown key" "$T/s/x.png" -- "$CLI" render "$B" -o "$T/s/x.png"
expect 4 "cannot open .*nothere.json" "" -- "$CLI" animate "$T/nothere.json"

# command line
expect 2 "the scene has frames 1 to 20" "$T/s/out3" -- "$CLI" animate "$S" --frames 0:5 -o "$T/s/out3"
expect 2 "first frame is after the last" "$T/s/out3" -- "$CLI" animate "$S" --frames 9:3 -o "$T/s/out3"
expect 2 "--frames needs A:B" "$T/s/out3" -- "$CLI" animate "$S" --frames x -o "$T/s/out3"
expect 2 "--method does not apply here" "$T/s/out3" -- "$CLI" animate "$S" --method arap -o "$T/s/out3"
expect 2 "--evaluation must be" "$T/s/out3" -- "$CLI" animate "$S" --evaluation fast -o "$T/s/out3"
expect 2 "needs the linear solver" "$T/s/out3" -- "$CLI" animate "$T/s/arap.json" --evaluation affine -o "$T/s/out3"
expect 2 "expected: cagedeform animate" "" -- "$CLI" animate
expect 0 "animate SCENE.json" "" -- "$CLI" --help
expect 0 "pc2-merge OUT.pc2" "" -- "$CLI" --help
expect 0 "render MESH.obj" "" -- "$CLI" --help
"$CLI" animate "$S" --frames 4 -o "$T/one" -q 2>"$T/stderr"; rc=$?
check "--frames A runs one frame" [ $rc = 0 ] && [ "$(pc2_int "$T/one/out/tube.pc2" 28)" = 1 ] &&
    [ "$(pc2_float "$T/one/out/tube.pc2" 20)" = 4 ]
check "quiet means silent" [ ! -s "$T/stderr" ]

# pc2-merge refuses what does not fit together, and writes nothing
"$CLI" animate "$S" --frames 1:5 -o "$T/m1" -q && "$CLI" animate "$S" --frames 9:20 -o "$T/m3" -q ||
    bad "parts for merge tests"
expect 3 "frames are missing" "$T/x.pc2" -- "$CLI" pc2-merge "$T/x.pc2" "$T/m1/out/tube.pc2" "$T/m3/out/tube.pc2"
expect 3 "overlap" "$T/x.pc2" -- "$CLI" pc2-merge "$T/x.pc2" "$T/m1/out/tube.pc2" "$T/m1/out/tube.pc2"
expect 3 "points" "$T/x.pc2" -- "$CLI" pc2-merge "$T/x.pc2" "$T/m1/out/tube.pc2" "$T/m3/out/box.pc2"
head -c 1000 "$P" > "$T/trunc.pc2"
expect 3 "truncated" "$T/x.pc2" -- "$CLI" pc2-merge "$T/x.pc2" "$T/trunc.pc2"
expect 3 "not a PC2" "$T/x.pc2" -- "$CLI" pc2-merge "$T/x.pc2" "$S"
expect 4 "cannot open" "$T/x.pc2" -- "$CLI" pc2-merge "$T/x.pc2" "$T/none.pc2"
expect 2 "expected: cagedeform pc2-merge" "" -- "$CLI" pc2-merge "$T/x.pc2"

# a failure midway: the finished frames stay, the message names the frame
sed -e 's|"obj": "out/{model}_{frame:03}.obj"|"obj": "seq/{frame}/{model}.obj"|' \
    -e 's|"cage_obj": "out/cage_{frame}.obj", ||' "$S" > "$T/s/mid.json"
mkdir -p "$T/mid/seq" && echo blocker > "$T/mid/seq/0005"
expect 4 "frame 5 failed: .*seq/0005/tube.obj" "" -- "$CLI" animate "$T/s/mid.json" -o "$T/mid" --threads 1
check "frames before the failure kept" [ -s "$T/mid/seq/0004/tube.obj" ] && [ -s "$T/mid/seq/0004/box.obj" ]
check "partial PC2 holds the finished frames" [ "$(pc2_int "$T/mid/out/tube.pc2" 28)" = 4 ] && \
    [ "$(stat -c %s "$T/mid/out/tube.pc2")" = $((32 + NT * 4 * 12)) ]
grep -q "continue with --frames 5:20" "$T/stderr" && ok || bad "no hint to continue: $(cat "$T/stderr")"
find "$T/mid" -name '*.tmp.*' | grep -q . && bad "temporary files left after a failure" || ok

# SIGINT: stop after the current frame, keep the finished frames, partial PC2 with a true header
sed 's/"frames": 20/"frames": 200000/; s|"obj": "out/{model}_{frame:03}.obj", ||' "$S" > "$T/s/long.json"
"$CLI" animate "$T/s/long.json" -o "$T/int" --threads 1 2>"$T/int.err" &
pid=$!
# wait for frame 40 however long the start takes (a loaded machine, a sanitizer build): SIGINT sent
# earlier would be lost, a background job ignores it until animate installs its handler
for i in $(seq 1 2400); do [ -e "$T/int/out/cage_0040.obj" ] && break; sleep 0.05; done
kill -INT $pid; wait $pid; rc=$?
check "interrupted run exits 6" [ $rc = 6 ]
grep -q "interrupted after" "$T/int.err" && ok || bad "no interruption message: $(cat "$T/int.err")"
n=$(pc2_int "$T/int/out/tube.pc2" 28)
check "partial PC2 header" [ "$n" -gt 0 ] && [ "$n" -lt 200000 ] &&
    [ "$(stat -c %s "$T/int/out/tube.pc2")" = $((32 + NT * n * 12)) ]
check "cage frames up to the PC2's" [ -s "$T/int/out/cage_$(printf %04d "$n").obj" ]
check "cage PC2 as long as the model's" [ "$(pc2_int "$T/int/out/cage.pc2" 28)" = "$n" ]
find "$T/int" -name '*.tmp.*' | grep -q . && bad "temporary files left after SIGINT" || ok
rm -rf "$T/int"

# preview pictures
png_wh() { od -A n -t u1 -j 16 -N 8 "$1" | awk '{print $3 * 256 + $4, $7 * 256 + $8}'; }
expect 0 "" "" -- "$CLI" render "$S" --frame 20 --cage -o "$T/f20.png" -q
printf '\x89PNG\r\n\x1a\n' | cmp -s -n 8 - "$T/f20.png" && ok || bad "not a PNG"
check "PNG 480x360" [ "$(png_wh "$T/f20.png")" = "480 360" ]
expect 0 "" "" -- "$CLI" render "$D/model_twist.obj" "$D/cage_twist.obj" -o "$T/twist.png" --size 200x120 --view 0,90 -q
check "PNG 200x120" [ "$(png_wh "$T/twist.png")" = "200 120" ]
expect 2 "--size needs" "$T/y.png" -- "$CLI" render "$S" -o "$T/y.png" --size 10
expect 2 "--frame 99: the scene has frames 1 to 20" "$T/y.png" -- "$CLI" render "$S" --frame 99 -o "$T/y.png"
expect 2 "-o OUT.png is required" "" -- "$CLI" render "$S"

# the shipped example scenes run on the demo geometry (a few frames each)
mkdir -p "$T/ex/examples/scenes" && cp "$ROOT"/examples/scenes/*.json "$T/ex/examples/scenes/" &&
    ln -s "$D" "$T/ex/demo_out"
for f in "$T"/ex/examples/scenes/*.json; do
    start=$(grep -o '"start": *[0-9]*' "$f" | grep -o '[0-9]*$'); start=${start:-1}
    expect 0 "" "" -- "$CLI" animate "$f" --frames "$start:$((start + 2))" -o "$T/exout/$(basename "$f" .json)" -q
done
# the complete example of docs/formats.md is examples/scenes/complete.json (which ran above)
awk '/^## Scene files/ {a = 1} a && /^```json/ {j = 1; next} j && /^```/ {exit} j {print}' \
    "$ROOT/docs/formats.md" > "$T/doc.json"
cmp -s "$T/doc.json" "$ROOT/examples/scenes/complete.json" && ok ||
    bad "the example of docs/formats.md differs from examples/scenes/complete.json"
# one frame of the demo model: the PC2 equals deform with the written cage
if [ -f "$T/ex/examples/scenes/bend.json" ]; then
    "$CLI" animate "$T/ex/examples/scenes/bend.json" --frames 24:24 -o "$T/bend" -q || bad "bend example frame 24"
    "$CLI" deform "$D/model.obj" "$D/cage.obj" "$T/bend/bend/cage_0024.obj" -o "$T/d.obj" -q || bad "deform bend 24"
    obj_coords "$T/d.obj" > "$T/a.txt"; pc2_sample "$T/bend/bend/tube.pc2" 0 > "$T/b.txt"
    d=$(maxdiff "$T/a.txt" "$T/b.txt"); below "$d" 2e-6 && ok || bad "demo model frame 24 differs from deform by $d"
fi

echo "$pass passed, $fail failed"
[ "$fail" = 0 ]
