#!/bin/bash
# Timing lines of the command line: every part is printed, the parts add up
# to the set-up, bind + set-up + interpolation + write to the total, and the
# total is within the command's wall time.  Values are never checked (the
# tests do not depend on timing).  Ends with "N passed, N failed".
BUILD=${1:-build}
CLI="$(cd "$(dirname "$0")/.." && pwd)/$BUILD/cagedeform"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
pass=0; fail=0
ok()  { pass=$((pass+1)); }
bad() { fail=$((fail+1)); echo "  FAIL timings: $*" >&2; }
now() { date +%s.%N; }

# run NAME command...: stderr to $T/NAME.err, wall seconds to $T/NAME.wall
run() {
    local name=$1; shift
    local t0; t0=$(now)
    "$@" >"$T/$name.out" 2>"$T/$name.err" || { bad "$name: $* failed: $(head -c 300 "$T/$name.err")"; return 1; }
    echo "$(now) - $t0" | bc -l > "$T/$name.wall"
}

# line_adds_up NAME PARTS...: the summary line has these set-up parts, they
# add up to the set-up, and the phases to the total, within the wall time
line_adds_up() {
    local name=$1; shift
    local line
    line=$(grep -E '(^bind [0-9.]+ s \(|^set-up )' "$T/$name.err" | grep -E '; total [0-9.]+ s$' | head -n 1)
    [ -n "$line" ] || { bad "$name: no timing line in: $(head -c 400 "$T/$name.err")"; return; }
    for part in "$@"; do
        echo "$line" | grep -qE "[:,] $part [0-9]+\.[0-9]{3}" || { bad "$name: part '$part' missing: $line"; return; }
    done
    echo "$line" | awk -v wall="$(cat "$T/$name.wall")" -v name="$name" '
        function num(after,   s) { if (!match($0, after "[0-9]+\\.[0-9]+")) return -1
                                   s = substr($0, RSTART, RLENGTH); sub(after, "", s); return s + 0 }
        {
            bind = num("^bind "); if (bind < 0) bind = 0
            setup = num("set-up "); interp = num("; interpolation "); if (interp < 0) interp = 0
            write = num("; write "); total = num("; total ")
            parts = $0; sub(/.*set-up [0-9.]+ s: /, "", parts); sub(/;.*/, "", parts)
            n = split(parts, p, ", "); sum = 0
            for (i = 1; i <= n; i++) { gsub(/ \([a-z ]+\)/, "", p[i]); k = split(p[i], w, " "); sum += w[k] }
            err = ""
            if (setup < 0 || write < 0 || total < 0) err = "a phase is missing"
            else if (sum - setup > 0.0006 * n || setup - sum > 0.0006 * n)
                err = "parts add up to " sum ", set-up " setup
            else if (bind + setup + interp + write - total > 0.003 || total - (bind + setup + interp + write) > 0.003)
                err = "phases add up to " bind + setup + interp + write ", total " total
            else if (total > wall + 0.001) err = "total " total " s is more than the command took (" wall " s)"
            if (err != "") { print name ": " err ": " $0; exit 1 }
        }' && ok || bad "$name: see above"
}

echo "timings tests"
run demo "$CLI" demo -o "$T/demo" && ok
D=$T/demo
grep -qE '^first bind [0-9.]+ s: kernels [0-9.]+ s \((built now|loaded from|built or loaded)' "$T/demo.out" && ok ||
    bad "demo: no first-bind line with the kernels: $(head -c 600 "$T/demo.out")"
grep -qE '^bind [0-9.]+ s \([0-9.]+ M vertex-triangle pairs/s: [0-9]+ vertices x [0-9]+ cage triangles\), a second' \
    "$T/demo.out" && ok || bad "demo: no second-bind rate: $(head -c 600 "$T/demo.out")"

run bind "$CLI" bind "$D/model.obj" "$D/cage.obj" -o "$T/m.cgb" &&
    line_adds_up bind read checks device kernels "outside test" other
grep -qE 'kernels [0-9.]+ \((cached|built|built or cached)\)' "$T/bind.err" && ok ||
    bad "bind: kernels not cached/built"
! grep -q '^timings (seconds)' "$T/bind.err" && ok || bad "bind: the table without --timings"

# --timings and CAGEDEFORM_VERBOSE: the table, whose bind parts add up too
for how in flag env; do
    if [ $how = flag ]; then run table "$CLI" bind "$D/model.obj" "$D/cage.obj" -o "$T/m.cgb" --timings
    else run table env CAGEDEFORM_VERBOSE=1 "$CLI" bind "$D/model.obj" "$D/cage.obj" -o "$T/m.cgb"; fi
    line_adds_up table read checks device kernels "outside test" other
    for row in total bind prepare kernel careful normalize set-up read checks device kernels "outside test" other \
        write; do
        grep -qE "^ +$row +[0-9]+\.[0-9]{3}" "$T/table.err" || { bad "$how: table row '$row' missing"; continue; }
        ok
    done
    # five values printed to the millisecond: their rounding alone is up to 2.5 ms
    awk '/^  bind /{b=$2} /^    (prepare|kernel|careful|normalize) /{s+=$2}
         END {d = b - s; if (d < 0) d = -d; exit !(b > 0 && d <= 0.0026)}' "$T/table.err" && ok ||
        bad "$how: the bind's rows do not add up: $(grep -E '^ +(bind|prepare|kernel|careful|normalize) ' \
            "$T/table.err")"
done

run deform "$CLI" deform "$D/model.obj" "$D/cage.obj" "$D/cage_twist.obj" -o "$T/d.obj" &&
    line_adds_up deform read checks device kernels "outside test" other
grep -qE '; interpolation [0-9.]+ s; write' "$T/deform.err" && ok || bad "deform: no interpolation in the line"
printf '0 -2.12 -0.62 -0.62\n35 2.12 0.38 0.62\n' > "$T/h.txt"
run deform_h "$CLI" deform "$D/model.obj" "$D/cage.obj" --handles "$T/h.txt" -o "$T/dh.obj" &&
    line_adds_up deform_h read checks "cage solve" device kernels "outside test" other
run apply "$CLI" apply "$T/m.cgb" "$D/cage_bend.obj" -o "$T/a.obj" && line_adds_up apply read checks device other
run ref "$CLI" bind "$D/model.obj" "$D/cage.obj" -o "$T/r.cgb" --backend reference &&
    line_adds_up ref read checks device kernels "outside test" other
grep -qE 'kernels 0\.000 \(none\)' "$T/ref.err" && ok || bad "reference backend: kernels should be none"
run quiet "$CLI" bind "$D/model.obj" "$D/cage.obj" -o "$T/q.cgb" -q
[ ! -s "$T/quiet.err" ] && ok || bad "-q still printed: $(head -c 300 "$T/quiet.err")"

# warm builds (or finds) every kernel; a second run finds them all in the cache
run warm "$CLI" warm && ok
grep -qE '^warm: kernels ready: single precision (cached|built|built or cached) \([0-9.]+ s\)' "$T/warm.err" && ok ||
    bad "warm: no kernels-ready line: $(head -c 300 "$T/warm.err")"
run warm2 "$CLI" warm && ok
if grep -q 'Portable Computing Language' "$T/demo.out"; then
    grep -qE '^warm: kernels ready: single precision cached .*(double precision cached|not available)' "$T/warm2.err" &&
        ok || bad "warm twice: PoCL's cache should hold every kernel: $(cat "$T/warm2.err")"
fi
# the outside test says how many points needed a winding number
run outside "$CLI" bind "$D/model.obj" "$D/cage.obj" -o "$T/o.cgb" --timings
grep -qE '^ +outside test +[0-9.]+  0 of [0-9]+ points outside the cage \(winding numbers for [0-9]+ points' \
    "$T/outside.err" && ok || bad "outside row: $(grep 'outside test' "$T/outside.err")"

echo "$pass passed, $fail failed"
[ "$fail" = 0 ]
