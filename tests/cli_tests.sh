#!/bin/bash
# Command-line tests: exit codes, messages, no partial outputs, agreement
# between bind+apply and deform.  Ends with "N passed, N failed".
BUILD=${1:-build}
CLI="$(cd "$(dirname "$0")/.." && pwd)/$BUILD/cagedeform"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
pass=0; fail=0
ok()  { pass=$((pass+1)); }
bad() { fail=$((fail+1)); echo "  FAIL cli: $*" >&2; }

# expect CODE PATTERN OUTFILE -- command...: exit code, message, no output file
expect() {
    local code=$1 pattern=$2 out=$3; shift 4
    "$@" >"$T/stdout" 2>"$T/stderr"; local rc=$?
    if [ "$rc" != "$code" ]; then bad "$* -> exit $rc, expected $code: $(head -c 300 "$T/stderr")"; return; fi
    if [ -n "$pattern" ] && ! grep -qiE -- "$pattern" "$T/stderr" "$T/stdout"; then
        bad "$* -> message lacks '$pattern': $(head -c 300 "$T/stderr")"; return
    fi
    if [ -n "$out" ] && ls "$out"* >/dev/null 2>&1; then bad "$* left $(ls "$out"*)"; return; fi
    ok
}

echo "cli tests"
expect 0 "usage" "" -- "$CLI" --help
expect 2 "usage" "" -- "$CLI"
expect 2 "unknown command" "" -- "$CLI" frobnicate
expect 2 "unknown option" "" -- "$CLI" bind a.obj b.obj --frob
expect 2 "needs a value" "" -- "$CLI" bind a.obj b.obj -o
expect 2 "-o MODEL.cgb is required" "" -- "$CLI" bind a.obj b.obj
expect 0 "" "" -- "$CLI" --version
expect 0 "" "" -- "$CLI" devices

# the demo builds its own model and cage
expect 0 "bind" "" -- "$CLI" demo -o "$T/demo" --quiet
[ -s "$T/demo/model_bend.obj" ] && ok || bad "demo wrote no model_bend.obj"
D=$T/demo
expect 0 "" "" -- "$CLI" bind "$D/model.obj" "$D/cage.obj" -o "$T/m.cgb" -q
expect 0 "" "" -- "$CLI" apply "$T/m.cgb" "$D/cage_twist.obj" -o "$T/a.obj" -q
expect 0 "" "" -- "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_twist.obj" -o "$T/b.obj" -q
cmp -s "$T/a.obj" "$T/b.obj" && ok || bad "apply and deform outputs differ"
expect 0 "" "" -- "$CLI" apply "$T/m.cgb" "$D/cage_twist.obj" --model "$D/model.obj" -o "$T/c.obj" -q
cmp -s "$T/a.obj" "$T/c.obj" && ok || bad "apply --model output differs"
# reference backend agrees with OpenCL to float precision
expect 0 "" "" -- "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_bulge.obj" -o "$T/r.obj" --backend reference \
    --precision double -q
expect 0 "" "" -- "$CLI" apply "$T/m.cgb" "$D/cage_bulge.obj" -o "$T/o.obj" -q
diff_max=$(paste -d' ' <(grep '^v ' "$T/r.obj") <(grep '^v ' "$T/o.obj") |
    awk '{for(i=2;i<=4;i++){d=$i-$(i+4); if(d<0)d=-d; if(d>m)m=d}} END {print m+0}')
awk -v d="$diff_max" 'BEGIN {exit !(d < 1e-4)}' && ok || bad "reference vs OpenCL differ by $diff_max"

# bad inputs: exit code, message, nothing written
expect 4 "no-such.obj" "$T/x.cgb" -- "$CLI" bind "$T/no-such.obj" "$D/cage.obj" -o "$T/x.cgb"
head -n 40 "$D/cage.obj" | grep -v '^f' > "$T/open.obj"; grep '^f' "$D/cage.obj" | tail -n +2 >> "$T/open.obj"
expect 3 "not closed" "$T/x.cgb" -- "$CLI" bind "$D/model.obj" "$T/open.obj" -o "$T/x.cgb"
expect 3 "open.obj" "$T/x.cgb" -- "$CLI" bind "$D/model.obj" "$T/open.obj" -o "$T/x.cgb"
# a cage whose triangles have vertices of their own is closed only once they are welded: the command line
# (not the library) suggests --weld, and --weld makes it valid
awk '/^v / {v[++n] = $0}
     /^f / {for (k = 2; k <= 4; k++) {split($k, c, "/"); print v[c[1]]}
            f = f sprintf("f %d %d %d\n", m + 1, m + 2, m + 3); m += 3}
     END {printf "%s", f}' "$D/cage.obj" > "$T/unwelded.obj"
expect 3 "not closed.*weld them first: --weld" "" -- "$CLI" check "$T/unwelded.obj"
expect 3 "not closed.*weld them first: --weld" "$T/x.cgb" -- "$CLI" bind "$D/model.obj" "$T/unwelded.obj" -o "$T/x.cgb"
expect 0 "valid cage" "" -- "$CLI" check "$T/unwelded.obj" --weld
grep '^v' "$D/cage.obj" > "$T/cage_small.obj"; grep '^f' "$D/cage.obj" | head -n 60 >> "$T/cage_small.obj"
expect 3 "" "$T/x.obj" -- "$CLI" apply "$T/m.cgb" "$T/cage_small.obj" -o "$T/x.obj"
expect 3 "vertices" "$T/x.obj" -- "$CLI" apply "$T/m.cgb" "$D/model.obj" -o "$T/x.obj"
expect 3 "does not match|vertices" "$T/x.obj" -- "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/model.obj" -o "$T/x.obj"
head -c 1000 "$T/m.cgb" > "$T/trunc.cgb"
expect 3 "truncated" "$T/x.obj" -- "$CLI" apply "$T/trunc.cgb" "$D/cage_bend.obj" -o "$T/x.obj"
cp "$T/m.cgb" "$T/corrupt.cgb"; printf '\x55' | dd of="$T/corrupt.cgb" bs=1 seek=5000 conv=notrunc 2>/dev/null
expect 3 "corrupted" "$T/x.obj" -- "$CLI" apply "$T/corrupt.cgb" "$D/cage_bend.obj" -o "$T/x.obj"
expect 3 "not a cagedeform bind file" "$T/x.obj" -- "$CLI" apply "$D/cage.obj" "$D/cage_bend.obj" -o "$T/x.obj"
expect 3 "not the bound model" "$T/x.obj" -- \
    "$CLI" apply "$T/m.cgb" "$D/cage_bend.obj" --model "$D/cage.obj" -o "$T/x.obj"
expect 4 "cannot|No such" "" -- "$CLI" apply "$T/m.cgb" "$D/cage_bend.obj" -o "$T/no/such/dir/x.obj"
ls "$T/no" >/dev/null 2>&1 && bad "created a directory" || ok
if [ -w /dev/full ] && [ -c /dev/full ]; then
    expect 4 "" "" -- "$CLI" apply "$T/m.cgb" "$D/cage_bend.obj" -o /dev/full
fi

# cage solve from handles, and its refusals (line numbers, nothing written)
{ printf '# fix the left ring, lift the right one\n'
  printf '0 -2.12 -0.62 -0.62\n1 -2.12 0.62 -0.62\n2 -2.12 0.62 0.62\n3 -2.12 -0.62 0.62\n'
  printf '32 2.12 0.38 -0.62\n33 2.12 1.62 -0.62\n34 2.12 1.62 0.62\n35 2.12 0.38 0.62\n'; } > "$T/h.txt"
expect 0 "" "" -- "$CLI" cage "$D/cage.obj" "$T/h.txt" -o "$T/dc.obj" -q
v34=$(grep '^v ' "$T/dc.obj" | sed -n 35p)
[ "$(echo "$v34" | awk '{print ($3 > 1.3 && $3 < 1.9) ? "ok" : "no"}')" = ok ] && ok ||
    bad "handle 34 not near its target: $v34"
expect 0 "" "" -- "$CLI" cage "$D/cage.obj" "$T/h.txt" -o "$T/dce.obj" --exact --method arap -q
[ "$(grep '^v ' "$T/dce.obj" | sed -n 35p | awk '{print $2, $3, $4}')" = "2.12 1.62 0.62" ] && ok ||
    bad "--exact did not meet handle 34"
expect 0 "" "" -- "$CLI" deform "$D/model.obj" "$D/cage.obj" --handles "$T/h.txt" -o "$T/dh.obj" -q
printf '0 1 2\n' > "$T/h1.txt";  expect 3 "h1.txt:1: expected" "$T/x.obj" -- \
    "$CLI" cage "$D/cage.obj" "$T/h1.txt" -o "$T/x.obj"
printf '# c\n36 0 0 0\n' > "$T/h2.txt"; expect 3 "h2.txt:2: .*out of range" "$T/x.obj" -- \
    "$CLI" cage "$D/cage.obj" "$T/h2.txt" -o "$T/x.obj"
printf '1 0 0 0\n1 1 1 1\n' > "$T/h3.txt"; expect 3 "h3.txt:2: .*already a handle \\(line 1\\)" "$T/x.obj" -- \
    "$CLI" cage "$D/cage.obj" "$T/h3.txt" -o "$T/x.obj"
printf '1 0 nan 0\n' > "$T/h4.txt"; expect 3 "h4.txt:1: .*not finite" "$T/x.obj" -- \
    "$CLI" cage "$D/cage.obj" "$T/h4.txt" -o "$T/x.obj"
printf '# nothing\n\n' > "$T/h5.txt"; expect 3 "no handles" "$T/x.obj" -- \
    "$CLI" cage "$D/cage.obj" "$T/h5.txt" -o "$T/x.obj"
printf 'x 0 0 0\n' > "$T/h6.txt"; expect 3 "h6.txt:1: .*not an integer" "$T/x.obj" -- \
    "$CLI" deform "$D/model.obj" "$D/cage.obj" --handles "$T/h6.txt" -o "$T/x.obj"
expect 2 "positive" "" -- "$CLI" cage "$D/cage.obj" "$T/h.txt" -o "$T/x.obj" --weight -1

# automatic cages: the command, deform --autocage, a scene without a cage
expect 0 "" "" -- "$CLI" autocage "$D/model.obj" -o "$T/auto.obj" --triangles 60 -q
expect 0 "0 of [0-9]+ vertices outside" "" -- "$CLI" check "$T/auto.obj" "$D/model.obj"
nt=$(grep -c '^f ' "$T/auto.obj"); [ "$nt" -le 60 ] && [ "$nt" -ge 4 ] && ok ||
    bad "autocage made $nt triangles (at most 60 asked)"
printf '0 0 0 0\n' > "$T/auto_h.txt"
expect 0 "" "" -- "$CLI" deform "$D/model.obj" --autocage 60 --autocage-output "$T/auto2.obj" \
    --handles "$T/auto_h.txt" -o "$T/ad.obj" -q
cmp -s "$T/auto.obj" "$T/auto2.obj" && ok || bad "autocage is not deterministic (deform --autocage made another cage)"
printf '{"frames": 3, "models": ["%s"], "groups": [{"vertices": [0, 1], "keys": [%s]}], "outputs": {"pc2": "%s"}}\n' \
    "$D/model.obj" '{"frame": 1, "translate": [0, 0, 0]}, {"frame": 3, "translate": [0, 0.2, 0]}' "$T/auto.pc2" \
    > "$T/auto_scene.json"
expect 3 'needs "cage"' "$T/auto.pc2" -- "$CLI" animate "$T/auto_scene.json"
expect 0 "" "" -- "$CLI" animate "$T/auto_scene.json" --autocage 60 -q
[ "$(stat -c %s "$T/auto.pc2" 2>/dev/null)" = $((32 + 3 * 12 * $(grep -c '^v ' "$D/model.obj"))) ] && ok ||
    bad "animate --autocage: PC2 size wrong"
# a scene with its own cage: its groups number that cage's vertices, --autocage is refused
sed "s|\"frames\": 3,|\"frames\": 3, \"cage\": \"$D/cage.obj\",|" "$T/auto_scene.json" > "$T/caged_scene.json"
expect 2 "the scene has its cage .*--autocage is for scenes without" "" -- \
    "$CLI" animate "$T/caged_scene.json" --autocage 60 -q

echo "$pass passed, $fail failed"
[ "$fail" = 0 ]
