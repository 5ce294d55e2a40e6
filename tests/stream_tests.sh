#!/bin/bash
# Streamed evaluation (no dense weight matrix) against the dense path:
# deform and animate, every cage solver, both backends; the memory-limit
# decision and its message; OBJ sequences in chunks of frames.  Ends with
# "N passed, N failed".
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
CLI="$ROOT/$BUILD/cagedeform"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
pass=0; fail=0
ok()  { pass=$((pass+1)); }
bad() { fail=$((fail+1)); echo "  FAIL stream: $*" >&2; }

# run CODE PATTERN -- command...: exit code and message (extended regex)
run() {
    local code=$1 pattern=$2; shift 3
    "$@" >"$T/stdout" 2>"$T/stderr"; local rc=$?
    if [ "$rc" != "$code" ]; then bad "$* -> exit $rc, expected $code: $(head -c 400 "$T/stderr")"; return 1; fi
    if [ -n "$pattern" ] && ! grep -qE -- "$pattern" "$T/stderr" "$T/stdout"; then
        bad "$* -> message lacks '$pattern': $(head -c 400 "$T/stderr")"; return 1; fi
    ok
}
obj_coords() { grep '^v ' "$1" | awk '{print $2; print $3; print $4}'; }
# largest absolute difference of the vertices of two OBJ files
objdiff() {
    paste -d' ' <(obj_coords "$1") <(obj_coords "$2") |
        awk '{d=$1-$2; if(d<0)d=-d; if(d>m)m=d; n++} END {print (n ? m+0 : 1e30)}'
}
below() { awk -v a="$1" -v b="$2" 'BEGIN {exit !(a < b)}'; }
# two PC2 files: same header, samples within TOL
pc2_close() {
    cmp -s -n 32 "$1" "$2" || { echo 1e30; return; }
    paste -d' ' <(od -A n -v -t f4 -j 32 "$1" | tr -s ' ' '\n' | grep -v '^$') \
                <(od -A n -v -t f4 -j 32 "$2" | tr -s ' ' '\n' | grep -v '^$') |
        awk '{d=$1-$2; if(d<0)d=-d; if(d>m)m=d; n++} END {print (n ? m+0 : 1e30)}'
}

echo "stream tests"
"$CLI" demo -o "$T/demo" -q >/dev/null 2>&1 || bad "demo"
D=$T/demo
printf '0 -2.12 -0.62 -0.62\n1 -2.12 0.62 -0.62\n2 -2.12 0.62 0.62\n3 -2.12 -0.62 0.62\n' > "$T/h.txt"
printf '32 2.12 0.38 -0.62\n33 2.12 1.62 -0.62\n34 2.12 1.62 0.62\n35 2.12 0.38 0.62\n' >> "$T/h.txt"

# the decision: a small limit streams, a large one does not, --streaming forces it; a bad size is refused
run 0 "deform: streamed evaluation \(the dense weights would need 13.8 MiB, more than the memory limit of 1.0 MiB" -- \
    "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_twist.obj" -o "$T/s.obj" --memory-limit 1M
run 0 "deform: dense evaluation \(13.8 MiB of weights within the memory limit of 1.00 GiB, --memory-limit" -- \
    "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_twist.obj" -o "$T/d.obj" --memory-limit 1G
run 0 "deform: streamed evaluation \(--streaming" -- \
    "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_twist.obj" -o "$T/f.obj" --streaming
for size in 12Q -5 0 1.5GG; do
    run 2 "--memory-limit needs a size" -- "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_twist.obj" \
        -o "$T/x.obj" --memory-limit "$size"
done
[ -e "$T/x.obj" ] && bad "a refused run wrote its output" || ok
d=$(objdiff "$T/s.obj" "$T/d.obj"); below "$d" 1e-6 && ok || bad "streamed deform differs from dense by $d"
cmp -s "$T/s.obj" "$T/f.obj" && ok || bad "--streaming and --memory-limit streaming differ"
# a limit the dense weights need exactly is still dense
run 0 "deform: dense evaluation" -- "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_twist.obj" -o "$T/e.obj" \
    --memory-limit 14459904

# deform --handles: every solver, both backends
for backend in opencl reference; do
    for solver in "" "--laplacian cotan" "--exact" "--method arap"; do
        # shellcheck disable=SC2086
        "$CLI" deform "$D/model.obj" "$D/cage.obj" --handles "$T/h.txt" $solver --backend $backend -o "$T/hd.obj" -q ||
            bad "dense deform --handles $solver $backend"
        # shellcheck disable=SC2086
        "$CLI" deform "$D/model.obj" "$D/cage.obj" --handles "$T/h.txt" $solver --backend $backend -o "$T/hs.obj" -q \
            --memory-limit 2M || bad "streamed deform --handles $solver $backend"
        d=$(objdiff "$T/hd.obj" "$T/hs.obj")
        below "$d" 1e-6 && ok || bad "deform --handles $solver --backend $backend: streamed vs dense $d"
    done
done

# animate: a scene of two models, every solver, both backends; PC2 and cage PC2
mkdir -p "$T/s"
awk '/^v / {printf "v %.6f %.6f %.6f\n", $2 * 0.8, $3 * 0.8, $4 * 0.8; next} {print}' "$D/cage.obj" > "$T/s/box.obj"
# a tube of 4000 vertices inside the demo cage (the loops below run it 40 times)
awk 'BEGIN { pi = atan2(0, -1); A = 40; L = 100
    for (i = 0; i < L; i++) { x = -1.9 + 3.8 * i / (L - 1)
        for (j = 0; j < A; j++) { a = 2 * pi * j / A; r = 0.4 * (1 + 0.1 * sin(3 * a) * sin(5 * pi * i / L))
            printf "v %.6f %.6f %.6f\n", x, r * cos(a), r * sin(a) } }
    for (i = 0; i < L - 1; i++) for (j = 0; j < A; j++) {
        a = i * A + j + 1; b = i * A + (j + 1) % A + 1; printf "f %d %d %d %d\n", a, b, b + A, a + A } }' \
    > "$T/s/tube.obj"
scene() { # SOLVER-JSON OUTPUTS-JSON
cat <<JSON
{"fps": 24, "start": 1, "frames": 12, "cage": "../demo/cage.obj", $1
 "models": [{"path": "tube.obj"}, {"path": "box.obj"}],
 "groups": [
   {"name": "left", "vertices": [0, 1, 2, 3]},
   {"name": "right", "vertices": [32, 33, 34, 35], "interpolation": "smooth", "keys": [
     {"frame": 1, "translate": [0, 0, 0]},
     {"frame": 12, "translate": [-0.3, 1.5, 0], "rotate": {"axis": [0, 0, 1], "angle": 80}, "scale": 1.2}]}],
 "outputs": $2}
JSON
}
PC2_OUT='{"pc2": "out/{model}.pc2", "cage_pc2": "out/cage.pc2"}'
scene '' "$PC2_OUT" > "$T/s/uniform.json"
scene '"solver": {"laplacian": "cotan"},' "$PC2_OUT" > "$T/s/cotan.json"
scene '"solver": {"exact": true},' "$PC2_OUT" > "$T/s/exact.json"
scene '"solver": {"method": "arap", "iterations": 4},' "$PC2_OUT" > "$T/s/arap.json"
for backend in opencl reference; do
    for s in uniform cotan exact arap; do
        for ev in direct auto; do
            [ $s = arap ] && [ $ev = auto ] && continue
            base=$T/r_${s}_${backend}_$ev
            "$CLI" animate "$T/s/$s.json" --evaluation $ev --backend $backend -o "$base.dense" -q ||
                bad "dense animate $s $backend $ev"
            run 0 "animate: streamed evaluation" -- "$CLI" animate "$T/s/$s.json" --evaluation $ev \
                --backend $backend -o "$base.stream" --memory-limit 300K
            for m in tube box cage; do
                d=$(pc2_close "$base.dense/out/$m.pc2" "$base.stream/out/$m.pc2")
                below "$d" 1e-6 && ok || bad "animate $s $backend $ev: $m.pc2 streamed vs dense $d"
            done
        done
    done
done
grep -q "streamed run" "$T/stderr" && ok || bad "the streamed run did not say so"

# OBJ sequences in chunks of frames (the limit holds a few frames at a time), and a bind-file model beside a
# streamed one
scene '"solver": {"method": "arap", "iterations": 4},' \
    '{"pc2": "out/{model}.pc2", "obj": "out/{model}_{frame:02}.obj", "cage_obj": "out/cage_{frame}.obj"}' \
    > "$T/s/objs.json"
"$CLI" animate "$T/s/objs.json" -o "$T/od" -q || bad "dense animate with OBJ outputs"
run 0 "frames per chunk \(OBJ outputs keep whole frames\)" -- "$CLI" animate "$T/s/objs.json" -o "$T/os" \
    --streaming --memory-limit 1M
n=$(grep -c "frames per chunk" "$T/stderr"); [ "$n" = 1 ] && ok || bad "chunk line printed $n times"
grep -qE "animate: streamed run, ([2-9]|1[01]) frames per chunk" "$T/stderr" && ok ||
    bad "expected chunks of 2 to 11 frames: $(grep chunk "$T/stderr")"
for k in 01 05 12; do
    d=$(objdiff "$T/od/out/tube_$k.obj" "$T/os/out/tube_$k.obj"); below "$d" 1e-6 && ok || bad "tube OBJ $k: $d"
    cmp -s "$T/od/out/cage_00$k.obj" "$T/os/out/cage_00$k.obj" && ok || bad "cage OBJ $k differs"
done
d=$(pc2_close "$T/od/out/tube.pc2" "$T/os/out/tube.pc2"); below "$d" 1e-6 && ok || bad "tube.pc2 with OBJ outputs: $d"
ls "$T/os/out" | grep -q '\.tmp\.' && bad "temporary files left" || ok
"$CLI" bind "$T/s/box.obj" "$D/cage.obj" -o "$T/s/box.cgb" -q || bad "bind box"
sed 's|{"path": "box.obj"}|{"path": "box.obj", "bind": "box.cgb"}|' "$T/s/arap.json" > "$T/s/mixed.json"
run 0 "streamed evaluation" -- "$CLI" animate "$T/s/mixed.json" -o "$T/mx" --memory-limit 300K
for m in tube box; do
    d=$(pc2_close "$T/r_arap_opencl_direct.dense/out/$m.pc2" "$T/mx/out/$m.pc2")
    below "$d" 1e-6 && ok || bad "mixed bind file + streamed: $m.pc2 $d"
done

# render streams too
run 0 "render: streamed evaluation \(--streaming" -- \
    "$CLI" render "$T/s/arap.json" --frame 6 -o "$T/p.png" --streaming --size 64x48
[ -s "$T/p.png" ] && ok || bad "render --streaming wrote nothing"

# handle-space bindings: bind --handles + apply --handles equals deform --handles (within 1e-5 of the cage
# diagonal, 4.2), every linear solver; targets in any order; another handle set, ARAP and mixed-up kinds refused
for solver in "" "--laplacian cotan" "--exact" "--weight 0.3"; do
    # shellcheck disable=SC2086
    "$CLI" bind "$D/model.obj" "$D/cage.obj" --handles "$T/h.txt" $solver -o "$T/hb.cgb" -q ||
        bad "bind --handles $solver"
    "$CLI" apply "$T/hb.cgb" --handles "$T/h.txt" -o "$T/ha.obj" -q || bad "apply --handles ($solver)"
    # shellcheck disable=SC2086
    "$CLI" deform "$D/model.obj" "$D/cage.obj" --handles "$T/h.txt" $solver -o "$T/hd.obj" -q || bad "deform $solver"
    d=$(objdiff "$T/ha.obj" "$T/hd.obj"); below "$d" 4.2e-5 && ok || bad "apply --handles $solver vs deform: $d"
done
# 8 separable responses (f32), rest points and base (f64), the model's triangles, the cage: nothing more
need=$((64 + 100402 * (32 + 48) + 200800 * 12 + 36 * 24 + 68 * 12 + 32 + 16 + 8))
sz=$(stat -c %s "$T/hb.cgb"); [ "$sz" -le "$need" ] && ok || bad "handle-space bind file of $sz bytes: more than $need"
tac "$T/h.txt" > "$T/h_rev.txt"
"$CLI" apply "$T/hb.cgb" --handles "$T/h_rev.txt" -o "$T/hr.obj" -q && cmp -s "$T/ha.obj" "$T/hr.obj" && ok ||
    bad "targets in another order give another pose"
"$CLI" apply "$T/hb.cgb" --handles "$T/h.txt" --model "$D/model.obj" -o "$T/hm.obj" -q &&
    [ "$(objdiff "$T/hm.obj" "$T/ha.obj")" = 0 ] && ok || bad "apply --handles --model"
(head -n 7 "$T/h.txt"; echo "5 1 1 1") > "$T/h_other.txt"
run 3 "cage vertex 5, which is not a handle of this binding" -- "$CLI" apply "$T/hb.cgb" --handles "$T/h_other.txt" \
    -o "$T/hx.obj"
head -n 7 "$T/h.txt" > "$T/h_fewer.txt"
run 3 "7 targets for a binding of 8 handles" -- "$CLI" apply "$T/hb.cgb" --handles "$T/h_fewer.txt" -o "$T/hx.obj"
run 2 "ARAP is not affine" -- "$CLI" bind "$D/model.obj" "$D/cage.obj" --handles "$T/h.txt" --method arap -o "$T/hx.cgb"
run 2 "is a handle-space binding" -- "$CLI" apply "$T/hb.cgb" "$D/cage_twist.obj" -o "$T/hx.obj"
run 2 "holds weights" -- "$CLI" apply "$D/model.cgb" --handles "$T/h.txt" -o "$T/hx.obj"
run 2 "fixed when" -- "$CLI" apply "$T/hb.cgb" --handles "$T/h.txt" --exact -o "$T/hx.obj"
[ -e "$T/hx.obj" ] || [ -e "$T/hx.cgb" ] && bad "a refused run wrote its output" || ok
# a scene may name a handle-space bind file: the same caches as binding the model in the scene
"$CLI" bind "$T/s/tube.obj" "$D/cage.obj" --handles "$T/h.txt" -o "$T/s/tube_h.cgb" -q || bad "bind tube --handles"
sed 's|{"path": "tube.obj"}|{"path": "tube.obj", "bind": "tube_h.cgb"}|' "$T/s/uniform.json" > "$T/s/posed.json"
run 0 "evaluation affine" -- "$CLI" animate "$T/s/posed.json" -o "$T/posed"
d=$(pc2_close "$T/r_uniform_opencl_auto.dense/out/tube.pc2" "$T/posed/out/tube.pc2")
below "$d" 1e-6 && ok || bad "scene with a handle-space bind file: tube.pc2 differs by $d"
sed 's|{"path": "tube.obj"}|{"path": "tube.obj", "bind": "tube_h.cgb"}|' "$T/s/cotan.json" > "$T/s/posed_cotan.json"
run 3 "another cage solver" -- "$CLI" animate "$T/s/posed_cotan.json" -o "$T/px"
run 2 "handle-space bind file" -- "$CLI" animate "$T/s/posed.json" --evaluation direct -o "$T/px"

echo "$pass passed, $fail failed"
[ "$fail" = 0 ]
