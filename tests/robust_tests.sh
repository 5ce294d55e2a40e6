#!/bin/bash
# Hostile inputs and faults for the command line (docs/cli.md "Robustness").
# Every bad input is made here, in a temporary directory; each case checks
# the exit code (docs/cli.md "Exit codes"), that the message names the problem
# (file, line or element), that no output file (nor a temporary of one) is
# left behind, and that no sanitizer report appears (run under build-asan
# by `make test-asan`).  Ends with "N passed, N failed, N skipped".
#
# Cases marked KNOWN BUG reproduce a reported bug in another file: while the
# bug is there they count as skipped (with the reason); once it is fixed they
# count as passed.  ROBUST_STRICT=1 counts them as failures instead.
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
CLI="$ROOT/$BUILD/cagedeform"
T=$(mktemp -d "${TMPDIR:-/tmp}/cagedeform-robust-XXXXXX")
MNT=""
cleanup() {
    [ -n "$MNT" ] && umount "$MNT" 2>/dev/null
    rm -rf "$T"
}
trap cleanup EXIT
pass=0; fail=0; skip=0
ok()   { pass=$((pass+1)); }
bad()  { fail=$((fail+1)); echo "  FAIL robust: $*" >&2; }
skipped() { skip=$((skip+1)); echo "  skipped: $*" >&2; }
SANITIZER='ERROR: AddressSanitizer|ERROR: LeakSanitizer|runtime error:|UndefinedBehaviorSanitizer'
SANITIZER+='|AddressSanitizer:DEADLYSIGNAL'

# check CODE PATTERN OUT -- command...: runs the command (stdout/stderr kept
# in $T/stdout, $T/stderr) and sets WHY to "" if it behaved, else to why not.
check() {
    local code=$1 pattern=$2 out=$3; shift 4
    "$@" >"$T/stdout" 2>"$T/stderr"; local rc=$?
    WHY=""
    if grep -qE "$SANITIZER" "$T/stderr"; then
        WHY="sanitizer report: $(grep -m1 -E "$SANITIZER" "$T/stderr")"; return
    fi
    if [ "$rc" -ge 128 ]; then WHY="killed by signal $((rc-128))"; return; fi
    if [ "$rc" != "$code" ]; then WHY="exit $rc, expected $code: $(head -c 400 "$T/stderr")"; return; fi
    if [ -n "$pattern" ] && ! grep -qiE -- "$pattern" "$T/stderr" "$T/stdout"; then
        WHY="message lacks /$pattern/: $(head -c 400 "$T/stderr")"; return
    fi
    if [ -n "$out" ] && ls -d "$out" "$out".tmp.* >/dev/null 2>&1; then
        WHY="left $(ls -d "$out" "$out".tmp.* 2>/dev/null | tr '\n' ' ')"; return
    fi
}
# expect CODE PATTERN OUT -- command...
expect() {
    check "$@"
    shift 4
    if [ -z "$WHY" ]; then ok; else bad "$(basename "$1") ${*:2} -> $WHY"; fi
}
# known WHAT CODE PATTERN OUT -- command...: a reported bug (see the header)
known() {
    local what=$1; shift
    check "$@"
    shift 4
    if [ -z "$WHY" ]; then ok
    elif [ -n "${ROBUST_STRICT:-}" ]; then bad "KNOWN BUG ($what): $(basename "$1") ${*:2} -> $WHY"
    else skipped "KNOWN BUG ($what): $(basename "$1") ${*:2} -> $WHY"; fi
}
# no_temporaries DIR: no temporary output files left in DIR
no_temporaries() {
    if ls "$1" 2>/dev/null | grep -q '\.tmp\.'; then
        bad "temporary files left in $1: $(ls "$1" | grep '\.tmp\.' | head -3)"
    else
        ok
    fi
}

echo "robust tests"
[ -x "$CLI" ] || { echo "no $CLI: build first" >&2; echo "0 passed, 1 failed"; exit 1; }
cd "$T" || exit 2
mkdir -p out empty_icd

# ---------------------------------------------------------------- inputs
# cage: the cube [-1,1]^3, outward; model: a cube half its size inside
V=$(printf 'v %s\n' "-1 -1 -1" "1 -1 -1" "1 1 -1" "-1 1 -1" "-1 -1 1" "1 -1 1" "1 1 1" "-1 1 1")
F=$(printf 'f %s\n' "1 3 2" "1 4 3" "5 6 7" "5 7 8" "1 2 6" "1 6 5" "4 8 7" "4 7 3" "1 5 8" "1 8 4" "2 3 7" "2 7 6")
printf '%s\n%s\n' "$V" "$F" > cage.obj
echo "$V" | awk '{print $1, $2*0.5, $3*0.5, $4*0.5}' > model.obj
echo "$F" >> model.obj
echo "$V" | awk '{print $1, $2*1.2, $3*1.1, $4}' > deformed.obj
echo "$F" >> deformed.obj
# a model with texture coordinates, normals, groups (apply --model keeps them)
{ echo "mtllib m.mtl"; echo "$V" | awk '{print $1, $2*0.4, $3*0.4, $4*0.4}'
  echo "vt 0 0"; echo "vt 1 0"; echo "vn 0 0 1"
  echo "g part"; echo "usemtl red"; echo "$F" | awk '{print $1, $2"/1/1", $3"/2/1", $4"/1/1"}'; } > rich.obj
"$CLI" bind model.obj cage.obj -o m.cgb -q 2>/dev/null ||
    { echo "cannot bind the test model" >&2; echo "0 passed, 1 failed"; exit 1; }
printf '0 0 0 0\n7 1.5 1.5 1.5\n' > handles.txt

# pseudo-random bytes, the same every run (an LCG)
garbage() {
    local n=$1 x=12345 s="" i
    for ((i = 0; i < n; i++)); do
        x=$(( (x * 1103515245 + 12345) & 0x7fffffff )); s="$s\\$(printf '%03o' $(( (x >> 16) & 255 )))"
    done
    printf "$s"
}
# FNV-1a 64 over the payload words (docs/formats.md "Bind file"), written at offset 48
fix_checksum() {
    local f=$1 h=$(( 0xcbf29ce484222325 )) w s="" k
    for w in $(od -An -v -t x8 -j 64 "$f"); do h=$(( (h ^ 0x$w) * 0x100000001b3 )); done
    for k in 0 1 2 3 4 5 6 7; do s="$s\\x$(printf '%02x' $(( (h >> (8 * k)) & 255 )))"; done
    printf "$s" | dd of="$f" bs=1 seek=48 conv=notrunc status=none
}
# patch FILE OFFSET BYTES(printf escapes)
patch() { printf "$3" | dd of="$1" bs=1 seek="$2" conv=notrunc status=none; }

# ---------------------------------------------------------------- OBJ files
# each is refused as a model (bind) and as a cage (check), naming file and line
obj_case() { # NAME PATTERN: $T/NAME.obj must be refused
    expect 3 "$1.obj: line [0-9]+.*$2" out/$1.cgb -- "$CLI" bind "$1.obj" cage.obj -o out/$1.cgb
    expect 3 "$1.obj: line [0-9]+.*$2" "" -- "$CLI" check "$1.obj"
}
: > empty.obj;                                   obj_case empty "no vertices.*empty file"
printf '# only a comment\n\n   \n' > blank.obj;  obj_case blank "no vertices"
echo "$V" > onlyv.obj;                           obj_case onlyv "no faces"
head -c 70 cage.obj > trunc_v.obj;               obj_case trunc_v "v: "
{ echo "$V"; echo "$F" | head -5; printf 'f 1 3'; } > trunc_f.obj; obj_case trunc_f "face with 2 vertices"
garbage 3000 > garbage.obj;                      obj_case garbage "binary data"
head -c 2000 /dev/zero > zeros.obj;              obj_case zeros "binary data"
cp m.cgb bindfile.obj;                           obj_case bindfile "binary data"
printf '\xff\xfev\x000\x00 \x000\x00\n\x00' > utf16.obj; obj_case utf16 "binary data"
{ echo "$V"; echo "f 0 1 2"; echo "$F"; } > idx_zero.obj;          obj_case idx_zero "index 0 is invalid"
{ echo "$V"; echo "$F"; echo "f 1 2 9"; } > idx_range.obj
obj_case idx_range "corner 3.*index 9 is out of range"
{ echo "$V"; echo "f -9 1 2"; echo "$F"; } > idx_rel.obj
obj_case idx_rel "relative vertex index -9 is out of range"
{ echo "$V"; echo "f 1 2 x"; echo "$F"; } > idx_alpha.obj;         obj_case idx_alpha "corner 3 .'x'.*malformed index"
{ echo "$V"; echo "f 1/ 2 3"; echo "$F"; } > idx_slash.obj;        obj_case idx_slash "malformed index"
{ echo "$V"; echo "f 1//a 2 3"; echo "$F"; } > idx_vn.obj;         obj_case idx_vn "malformed index"
{ echo "$V"; echo "f 1 2 3/4/5/6"; echo "$F"; } > idx_four.obj;    obj_case idx_four "malformed index"
{ echo "$V"; echo "f 1 2.5 3"; echo "$F"; } > idx_float.obj;       obj_case idx_float "malformed index"
{ echo "$V"; echo "f 1 2 99999999999999999999999"; echo "$F"; } > idx_huge.obj; obj_case idx_huge "out of range"
{ echo "$V"; echo "f 1 2 2147483648"; echo "$F"; } > idx_2g.obj;   obj_case idx_2g "out of range"
{ echo "$V"; echo "f 1/3 2/1 3/1"; echo "$F"; } > idx_vt.obj
obj_case idx_vt "texture coordinate index 3 is out of range"
{ echo "$V"; echo "f 1//2 2//2 3//2"; echo "$F"; } > idx_vnr.obj;  obj_case idx_vnr "normal index 2 is out of range"
{ echo "$V"; echo "f 1 2"; echo "$F"; } > face2.obj;               obj_case face2 "face with 2 vertices"
{ echo "v 1 abc 2"; echo "$V"; echo "$F"; } > coord_alpha.obj
obj_case coord_alpha "value 2 .'abc'. is not a number"
{ echo "v 1 1.2.3 2"; echo "$V"; echo "$F"; } > coord_dots.obj;    obj_case coord_dots "is not a number"
{ echo "v 0x10 1 2"; echo "$V"; echo "$F"; } > coord_hex.obj;      obj_case coord_hex "is not a number"
{ echo "v 1,5 1 2"; echo "$V"; echo "$F"; } > coord_comma.obj;     obj_case coord_comma "is not a number"
{ echo "v nan 0 0"; echo "$V"; echo "$F"; } > coord_nan.obj;       obj_case coord_nan "'nan'. is not a finite number"
{ echo "v 0 -inf 0"; echo "$V"; echo "$F"; } > coord_inf.obj;      obj_case coord_inf "not a finite number"
{ echo "v 0 0 1e999"; echo "$V"; echo "$F"; } > coord_big.obj;     obj_case coord_big "'1e999'. is not a finite number"
{ echo "v 1 2"; echo "$V"; echo "$F"; } > coord_short.obj;         obj_case coord_short "2 coordinates .3 needed"
{ echo "$V"; echo "vn 0 1"; echo "$F"; } > vn_short.obj;           obj_case vn_short "vn: 2 values"
{ echo "$V"; echo "vt 0 nan"; echo "$F"; } > vt_nan.obj;           obj_case vt_nan "vt: .*not a finite number"
{ printf 'v 1 1 1'; for i in $(seq 2000); do printf ' 1'; done; echo; echo "$V"; echo "$F"; } > coord_many.obj
obj_case coord_many "v: more than [0-9]+ values"
# an exponent of 10 digits is a number (0 here); it once overflowed an int in
# tinyobjloader's own parser of the same text (seen under UBSan only)
{ echo "v 0.1 0.2 1e-2147483648"; echo "vt 0.5 1e-99999999999"
  echo "$V" | awk '{print $1, $2*0.5, $3*0.5, $4*0.5}'; echo "$F"; } > exp_long.obj
expect 0 "" "" -- "$CLI" check cage.obj exp_long.obj
expect 4 "cannot open .*no-such.obj" out/nf.cgb -- "$CLI" bind no-such.obj cage.obj -o out/nf.cgb
mkdir -p adir.obj
expect 4 "adir.obj.*directory" out/dir.cgb -- "$CLI" bind adir.obj cage.obj -o out/dir.cgb

# ---------------------------------------------------------------- cages
cage_case() { # NAME PATTERN: $T/NAME.obj is a readable OBJ but not a valid cage
    expect 3 "cage $1.obj: .*$2" out/$1.cgb -- "$CLI" bind model.obj "$1.obj" -o out/$1.cgb
    expect 3 "cage $1.obj: .*$2" "" -- "$CLI" check "$1.obj"
}
{ echo "$V"; echo "$F" | tail -n +2; } > c_open.obj
cage_case c_open "not closed: edge 0-1 belongs only to triangle"
{ echo "$V"; echo "v 0 -3 0"; echo "v 0 -3 1"; echo "$F"; echo "f 1 2 9"; echo "f 2 1 10"; } > c_fin.obj
cage_case c_fin "not edge-manifold: edge 0-1 is shared by 4 triangles"
{ echo "$V"; echo "$F" | awk 'NR==3 {print $1, $2, $4, $3; next} {print}'; } > c_orient.obj
cage_case c_orient "not consistently oriented: triangles [0-9]+ and [0-9]+"
{ echo "$V"; echo "$F"; echo "f 1 3 2"; } > c_dup.obj
cage_case c_dup "triangles 0 and 12 are duplicates"
{ echo "$V"; echo "$F"; echo "f 3 1 2"; } > c_dup2.obj;                            cage_case c_dup2 "duplicates"
{ echo "$V"; echo "$F" | tail -n +2; echo "f 1 3 3"; } > c_degen.obj
cage_case c_degen "triangle 11 is degenerate"
{ echo "$V"; echo "v 0 -1 -1"; echo "$F"; echo "f 1 9 2"; } > c_zero.obj
cage_case c_zero "triangle 12 .*zero area"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n' > c_three.obj
cage_case c_three "at least 4 vertices"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\n' > c_tris.obj
cage_case c_tris "at least 4 triangles"
{ echo "$V"; echo "v 5 5 5"; echo "$F"; } > c_unused.obj
cage_case c_unused "vertex 8 is not used"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\nf 1 3 4\nf 1 4 2\n' > c_flat.obj
cage_case c_flat "no volume|zero area|not closed|edge"
expect 0 "" "" -- "$CLI" check cage.obj model.obj

# ---------------------------------------------------------------- deformed cages of another topology
{ echo "$V"; echo "v 0 0 5"; echo "$F"; } > d_extra.obj
{ echo "$V" | head -7; echo "$F" | grep -v 8; } > d_fewer.obj
{ echo "$V"; echo "$F" | head -11; } > d_lesstri.obj
# same vertices, one face's diagonal swapped: a valid cage, other triangles
{ echo "$V"; echo "f 1 4 2"; echo "f 2 4 3"; echo "$F" | tail -n +3; } > d_swap.obj
expect 0 "" "" -- "$CLI" check d_swap.obj
for d in d_extra d_fewer d_lesstri d_swap; do
    expect 3 "$d.obj does not match" out/$d.obj -- "$CLI" apply m.cgb $d.obj -o out/$d.obj
    expect 3 "$d.obj does not match" out/$d.obj -- "$CLI" deform model.obj cage.obj $d.obj -o out/$d.obj
done
expect 3 "coord_nan.obj: line 1" out/dnan.obj -- "$CLI" apply m.cgb coord_nan.obj -o out/dnan.obj
expect 3 "c_open.obj.*does not match|not closed" out/dopen.obj -- "$CLI" apply m.cgb c_open.obj -o out/dopen.obj

# ---------------------------------------------------------------- handle files
h_case() { # NAME CONTENT(printf format) PATTERN (right after the file name: ":LINE: what")
    printf -- "$2" > "$1.txt"
    expect 3 "$1.txt$3" out/$1.obj -- "$CLI" cage cage.obj "$1.txt" -o out/$1.obj
    expect 3 "$1.txt$3" out/$1d.obj -- "$CLI" deform model.obj cage.obj --handles "$1.txt" -o out/$1d.obj
}
h_case h_empty '' ": no handles"
h_case h_comments '# nothing here\n\n  # still nothing\n' ": no handles"
h_case h_range '0 0 0 0\n8 1 1 1\n' ":2: handle index 8 is out of range"
h_case h_negative '-1 0 0 0\n' ":1: handle index -1 is out of range"
h_case h_repeat '0 0 0 0\n1 0 0 0\n0 1 1 1\n' ":3: cage vertex 0 is already a handle .line 1"
h_case h_nan '0 nan 0 0\n' ":1: coordinate 'nan' is not finite"
h_case h_inf '0 0 0 -inf\n' ":1: coordinate '-inf' is not finite"
h_case h_big '0 0 1e400 0\n' ":1: coordinate '1e400' is not finite"
h_case h_fields3 '0 0 0\n' ":1: expected 'INDEX X Y Z', found 3 fields"
h_case h_fields5 '0 0 0 0 0\n' ":1: expected 'INDEX X Y Z', found 5 fields"
h_case h_index '0.5 0 0 0\n' ":1: handle index '0.5' is not an integer"
h_case h_hugeidx '99999999999999999999 0 0 0\n' ":1: handle index"
h_case h_coord '0 x 0 0\n' ":1: coordinate 'x' is not a number"
h_case h_nul '0 0 0 0\n1 0\0000 0\n' ":2: binary data"
h_case h_long "0 0 0 $(printf '%0700d' 0)\n" ":1: line too long"
garbage 600 > h_garbage.txt
expect 3 "h_garbage.txt" out/hg.obj -- "$CLI" cage cage.obj h_garbage.txt -o out/hg.obj
expect 4 "cannot open .*no-such.txt" out/hn.obj -- "$CLI" cage cage.obj no-such.txt -o out/hn.obj
expect 0 "" "" -- "$CLI" cage cage.obj handles.txt -o out/good_cage.obj -q
[ -s out/good_cage.obj ] && ok || bad "cage with good handles wrote nothing"

# ---------------------------------------------------------------- bind files
b_case() { # NAME PATTERN [CODE]
    expect "${3:-3}" "$2" out/$1.obj -- "$CLI" apply "$1.cgb" deformed.obj -o out/$1.obj
}
SIZE=$(stat -c %s m.cgb)
: > b_empty.cgb;                                   b_case b_empty "b_empty.cgb is not a cagedeform bind file .too short"
head -c 5 m.cgb > b_5.cgb;                         b_case b_5 "b_5.cgb is not a cagedeform bind file .too short"
head -c 40 m.cgb > b_header.cgb
b_case b_header "b_header.cgb is truncated: 40 bytes, shorter than the 64-byte header"
head -c 64 m.cgb > b_only.cgb;                     b_case b_only "b_only.cgb is truncated: 64 of $SIZE bytes"
head -c $((SIZE - 8)) m.cgb > b_trunc.cgb
b_case b_trunc "b_trunc.cgb is truncated: $((SIZE - 8)) of $SIZE bytes"
cp m.cgb b_tail.cgb; printf 'xyz' >> b_tail.cgb;   b_case b_tail "b_tail.cgb has 3 bytes of trailing data"
cp m.cgb b_corrupt.cgb; patch b_corrupt.cgb 100 '\x55';       b_case b_corrupt "b_corrupt.cgb is corrupted: checksum"
cp m.cgb b_weights.cgb; patch b_weights.cgb $((SIZE - 20)) '\x01\x02'
b_case b_weights "b_weights.cgb is corrupted: checksum"
cp m.cgb b_sum.cgb; patch b_sum.cgb 50 '\x00';                b_case b_sum "b_sum.cgb is corrupted: checksum"
# version 2 is a handle-space binding (kind 1 at offset 12): a weights file relabelled 2 has kind 0
cp m.cgb b_version.cgb; patch b_version.cgb 8 '\x03'
b_case b_version "b_version.cgb: bind file format version 3, this program reads versions 1 and 2"
cp m.cgb b_kind.cgb; patch b_kind.cgb 8 '\x02'
b_case b_kind "b_kind.cgb: bind file format version 2 with an unknown kind 0"
cp m.cgb b_version0.cgb; patch b_version0.cgb 8 '\x00';       b_case b_version0 "format version 0"
cp m.cgb b_prec.cgb; patch b_prec.cgb 12 '\x07';              b_case b_prec "b_prec.cgb: unknown precision code 7"
cp m.cgb b_count.cgb; patch b_count.cgb 20 '\xff\xff\xff\x7f'; b_case b_count "b_count.cgb: implausible counts"
cp m.cgb b_neg.cgb; patch b_neg.cgb 16 '\xff\xff\xff\xff\xff\xff\xff\xff'; b_case b_neg "b_neg.cgb: implausible counts"
cp m.cgb b_m3.cgb; patch b_m3.cgb 24 '\x03'
b_case b_m3 "b_m3.cgb: implausible counts .* 3 cage vertices"
cp m.cgb b_payload.cgb; patch b_payload.cgb 41 '\x01'
b_case b_payload "b_payload.cgb: payload size [0-9]+ does not match the counts"
cp m.cgb b_points.cgb; patch b_points.cgb 16 '\x09'
b_case b_points "b_points.cgb: payload size|b_points.cgb is truncated"
sed 's/CDBIND\r/CDBIND/' m.cgb > b_text.cgb;       b_case b_text "b_text.cgb: damaged bind file header .*text mode"
cp model.obj b_obj.cgb;                             b_case b_obj "b_obj.cgb is not a cagedeform bind file .wrong magic"
garbage 1000 > b_garbage.cgb;                       b_case b_garbage "b_garbage.cgb is not a cagedeform bind file"
b_case no-such "cannot open no-such.cgb" 4
# checksum-valid files with bad structure (a bad writer, or a forger)
off_tris=$((64 + 8 * 24)); off_points=$((off_tris + 12 * 12)); off_mtris=$((off_points + 8 * 24))
off_w=$((off_mtris + 12 * 12))
cp m.cgb b_ctri.cgb; patch b_ctri.cgb $off_tris '\x63\x00\x00\x00'; fix_checksum b_ctri.cgb
b_case b_ctri "b_ctri.cgb: cage triangle 0 has an index out of range"
cp m.cgb b_mtri.cgb; patch b_mtri.cgb $off_mtris '\xff\xff\xff\xff'; fix_checksum b_mtri.cgb
b_case b_mtri "b_mtri.cgb: model triangle 0 has an index out of range"
cp m.cgb b_pnan.cgb; patch b_pnan.cgb $off_points '\x00\x00\x00\x00\x00\x00\xf8\x7f'; fix_checksum b_pnan.cgb
b_case b_pnan "b_pnan.cgb: point 0 is not finite"
cp m.cgb b_cnan.cgb; patch b_cnan.cgb 64 '\x00\x00\x00\x00\x00\x00\xf0\x7f'; fix_checksum b_cnan.cgb
known "bindfile.c: rest cage not checked for finite values" 3 "b_cnan.cgb: .*(cage|vertex).*finite" out/b_cnan.obj -- \
    "$CLI" apply b_cnan.cgb deformed.obj -o out/b_cnan.obj
cp m.cgb b_wnan.cgb; patch b_wnan.cgb $off_w '\x00\x00\xc0\x7f'; fix_checksum b_wnan.cgb
known "bindfile.c: weights not checked for finite values" 3 "b_wnan.cgb: .*(weight|finite)" out/b_wnan.obj -- \
    "$CLI" apply b_wnan.cgb deformed.obj -o out/b_wnan.obj
# not the bound model
expect 3 "cage.obj has 8 vertices|not the bound model" out/nb.obj -- \
    "$CLI" apply m.cgb deformed.obj --model cage.obj -o out/nb.obj
{ echo "$V" | awk '{print $1, $2*0.5, $3*0.5, $4*0.5}'; echo "v 0 0 0"; echo "$F"; } > model9.obj
expect 3 "model9.obj has 9 vertices but m.cgb was bound with 8: not the bound model" out/nb9.obj -- \
    "$CLI" apply m.cgb deformed.obj --model model9.obj -o out/nb9.obj
expect 3 "vertex 0 of rich.obj is not where it was" out/nbr.obj -- \
    "$CLI" apply m.cgb deformed.obj --model rich.obj -o out/nbr.obj
expect 0 "" "" -- "$CLI" apply m.cgb deformed.obj --model model.obj -o out/good_apply.obj -q
[ -s out/good_apply.obj ] && ok || bad "apply --model wrote nothing"

# ---------------------------------------------------------------- scene files (animate)
if "$CLI" --help 2>&1 | grep -q animate; then
    G='"groups": [{"vertices": [0, 1]}, {"vertices": [6, 7], "keys": [{"frame": 1, "translate": [0, 0, 0]}, '
    G+='{"frame": 4, "translate": [0.5, 0.2, 1]}]}]'
    O='"outputs": {"obj": "f_{frame}.obj", "pc2": "m.pc2"}'
    HEAD='"frames": 4, "cage": "cage.obj", "models": ["model.obj"]'
    s_case() { # NAME JSON PATTERN [CODE]
        printf '%s' "$2" > "$1.json"
        local pat="$1.json(:[0-9]+:[0-9]+)?: $3"
        [ -z "$3" ] && pat=""
        expect "${4:-3}" "$pat" "out/$1" -- "$CLI" animate "$1.json" -o "out/$1" -q
    }
    s_case s_ok_check "{$HEAD, $G, $O}" "" 0
    [ -s out/s_ok_check/f_0004.obj ] && [ -s out/s_ok_check/m.pc2 ] && ok || bad "animate wrote no frames"
    rm -rf out/s_ok_check
    s_case s_empty '' "JSON syntax error .unexpected end"
    s_case s_syntax "{$HEAD,
 \"models\": [\"model.obj\",], $G, $O}" "JSON syntax error"
    s_case s_trunc "{$HEAD, $G, \"outp" "JSON syntax error"
    s_case s_after "{$HEAD, $G, $O} {}" "unexpected text after the scene object"
    s_case s_array '[1, 2]' "expected a JSON object, found an array"
    s_case s_unknown "{\"frames\": 4, \"cage\": \"cage.obj\", \"modles\": [\"model.obj\"], $G, $O}" \
        "unknown key \"modles\" .did you mean \"models\""
    s_case s_twice "{\"frames\": 5, $HEAD, $G, $O}" "key \"frames\" appears twice"
    s_case s_type "{\"frames\": \"4\", \"cage\": \"cage.obj\", \"models\": [\"model.obj\"], $G, $O}" \
        "frames: expected an integer, found a string"
    s_case s_noframes "{\"cage\": \"cage.obj\", \"models\": [\"model.obj\"], $G, $O}" "needs \"frames\""
    s_case s_frames "{\"frames\": 1e300, \"cage\": \"cage.obj\", \"models\": [\"model.obj\"], $G, $O}" \
        "frames: .* is out of range"
    s_case s_nooutput "{$HEAD, $G}" "outputs: nothing to write"
    s_case s_vrange "{$HEAD, \"groups\": [{\"vertices\": [0, 99]}], $O}" \
        "groups\[0\].vertices\[1\]: cage vertex 99 is out of range"
    s_case s_vneg "{$HEAD, \"groups\": [{\"vertices\": [-1]}], $O}" "groups\[0\].vertices\[0\]: .*out of range"
    s_case s_vrepeat "{$HEAD, \"groups\": [{\"vertices\": [0, 1]}, {\"vertices\": [1]}], $O}" \
        "groups\[1\].vertices\[0\]: cage vertex 1 is already in groups\[0\]"
    s_case s_allhandles "{$HEAD, \"groups\": [{\"vertices\": [0, 1, 2, 3, 4, 5, 6, 7]}], $O}" \
        "groups: every cage vertex is a handle"
    K='[{"frame": 3, "translate": [0, 0, 0]}, {"frame": 2, "translate": [0, 0, 0]}]'
    s_case s_order "{$HEAD, \"groups\": [{\"vertices\": [0], \"keys\": $K}], $O}" \
        "groups\[0\].keys\[1\].frame: 2 is not after the previous key's frame 3"
    s_case s_vec "{$HEAD, \"groups\": [{\"vertices\": [0], \"keys\": [{\"frame\": 1, \"translate\": [0, 0]}]}], $O}" \
        "groups\[0\].keys\[0\].translate: expected an array of 3 numbers"
    K='[{"frame": 1, "rotate": {"axis": [0, 0, 0], "angle": 5}}]'
    s_case s_axis "{$HEAD, \"groups\": [{\"vertices\": [0], \"keys\": $K}], $O}" \
        "groups\[0\].keys\[0\].rotate.axis: the axis has no direction"
    s_case s_pattern "{$HEAD, $G, \"outputs\": {\"obj\": \"f.obj\"}}" "outputs.obj: \"f.obj\" needs \{frame\}"
    s_case s_placeholder "{$HEAD, $G, \"outputs\": {\"obj\": \"f{frme}.obj\"}}" "outputs.obj: unknown placeholder"
    s_case s_samename "{\"frames\": 4, \"cage\": \"cage.obj\", \"models\": [\"model.obj\", \"model.obj\"], $G, $O}" \
        "models\[1\]: models\[0\] already has the name"
    printf '{"frames": 4,\0 "cage": "x"}' > s_nul.json
    expect 3 "s_nul.json: binary data" out/s_nul -- "$CLI" animate s_nul.json -o out/s_nul -q
    s_case s_nocage "{\"frames\": 4, \"cage\": \"no-such.obj\", \"models\": [\"model.obj\"], $G, $O}" \
        "cage: cannot read no-such.obj" 4
    s_case s_badcage "{\"frames\": 4, \"cage\": \"c_open.obj\", \"models\": [\"model.obj\"], $G, $O}" \
        "cage: c_open.obj: the cage is not closed"
    s_case s_badmodel "{\"frames\": 4, \"cage\": \"cage.obj\", \"models\": [\"idx_zero.obj\"], $G, $O}" \
        "models\[0\].path: idx_zero.obj: line 9"
    s_case s_badbind "{\"frames\": 4, \"cage\": \"cage.obj\", \"models\": [{\"bind\": \"b_corrupt.cgb\"}], $G, $O}" \
        "models\[0\].bind: b_corrupt.cgb is corrupted"
    s_case s_otherbind "{\"frames\": 4, \"cage\": \"d_swap.obj\", \"models\": [{\"bind\": \"m.cgb\"}], $G, $O}" \
        "d_swap.obj|m.cgb|match|topology"
    # finite but huge keys: the targets overflow (the message names the frame and the handle, not the file)
    K='[{"frame": 1, "translate": [1e308, 0, 0], "scale": 1e308}, {"frame": 4, "translate": [-1e308, 1e308, 1]}]'
    printf '%s' "{$HEAD, \"groups\": [{\"vertices\": [0, 1]}, {\"vertices\": [6, 7], \"keys\": $K}], $O}" > s_inf.json
    expect 3 "frame 1 failed: .*vertex 6.* not finite" out/s_inf -- "$CLI" animate s_inf.json -o out/s_inf -q
    expect 4 "cannot open no-such.json" out/s_none -- "$CLI" animate no-such.json -o out/s_none
else
    skipped "scene files: this build has no animate command"
fi

# ---------------------------------------------------------------- warnings (exit 0)
echo "$V" | awk '{print $1, $2 + 10, $3, $4}' > outside.obj; echo "$F" >> outside.obj
expect 0 "warning: 8 of 8 vertices of outside.obj lie outside the cage" "" -- \
    "$CLI" bind outside.obj cage.obj -o out/w1.cgb -q
[ -s out/w1.cgb ] && ok || bad "a model outside the cage was not bound"
{ echo "$V" | awk '{print $1, $2*0.5, $3*0.5, $4*0.5}'; echo "v 0.3 0.2 0.99999999999"; echo "$F"; } > near.obj
expect 0 "warning: 1 of 9 points lie within 1e-6 .* of its surface" "" -- "$CLI" bind near.obj cage.obj -o out/w2.cgb -q
{ echo "$V"; echo "$F"; } > onsurface.obj
expect 0 "warning: 8 of 8 points lie within" "" -- "$CLI" bind onsurface.obj cage.obj -o out/w3.cgb -q
known "cli: vertices on the cage surface are also reported as outside it" 0 "" "" -- \
    sh -c "! \"$CLI\" bind onsurface.obj cage.obj -o out/w4.cgb -q 2>&1 | grep -q 'outside the cage'"
{ echo "$V"; echo "$F" | awk '{print $1, $2, $4, $3}'; } > inward.obj
expect 0 "warning: .*oriented inward" "" -- "$CLI" check inward.obj

# ---------------------------------------------------------------- faults
# no OpenCL platform: an empty vendor directory for the ICD loader
noicd() { env -u OCL_ICD_FILENAMES OCL_ICD_VENDORS="$T/empty_icd" "$@"; }
expect 4 "no OpenCL device found.*--backend reference" out/nd.cgb -- noicd "$CLI" bind model.obj cage.obj -o out/nd.cgb
expect 4 "no OpenCL device found" out/nd.obj -- noicd "$CLI" deform model.obj cage.obj deformed.obj -o out/nd.obj
expect 4 "no OpenCL device found" out/nd2.obj -- noicd "$CLI" apply m.cgb deformed.obj -o out/nd2.obj
expect 0 "no OpenCL devices" "" -- noicd "$CLI" devices
expect 0 "" "" -- noicd "$CLI" deform model.obj cage.obj deformed.obj -o out/nd_ref.obj --backend reference -q
[ -s out/nd_ref.obj ] && ok || bad "the reference backend wrote nothing without OpenCL"
expect 0 "" "" -- noicd "$CLI" apply m.cgb deformed.obj -o out/nd_ref2.obj --backend reference -q
cmp -s out/nd_ref.obj out/nd_ref2.obj 2>/dev/null || "$CLI" check cage.obj out/nd_ref2.obj >/dev/null 2>&1 && ok ||
    bad "reference apply without OpenCL"
# a kernel that does not build: PoCL's extra build flags break the source
if "$CLI" devices 2>/dev/null | grep -q "Portable Computing Language"; then
    expect 4 "building the float kernels .* failed: CL_BUILD_PROGRAM_FAILURE.*build log:" out/kb.cgb -- \
        env POCL_KERNEL_CACHE=0 POCL_EXTRA_BUILD_FLAGS="-D__kernel=struct" "$CLI" bind model.obj cage.obj -o out/kb.cgb
    grep -q "error:" "$T/stderr" && ok || bad "the kernel build failure shows no compiler error from the build log"
else
    skipped "kernel build failure: needs PoCL (POCL_EXTRA_BUILD_FLAGS)"
fi
# writes that fail: a device like /dev/full (written directly, never
# renamed onto; a private node, so that a writer that renamed onto it could
# not replace the real /dev/full), a file size limit (EFBIG, SIGXFSZ
# ignored), a full tmpfs when mount works
if mknod full c 1 7 2>/dev/null && (echo x > full) 2>&1 | grep -q "No space left"; then
    expect 4 "writing full failed: No space left on device" "" -- "$CLI" bind model.obj cage.obj -o full
    expect 4 "write full: No space left on device" "" -- "$CLI" apply m.cgb deformed.obj -o full --backend reference
    expect 4 "write full: No space left on device" "" -- \
        "$CLI" apply m.cgb deformed.obj --model model.obj -o full --backend reference
    expect 4 "write full: No space left on device" "" -- "$CLI" cage cage.obj handles.txt -o full
    [ -c full ] && ok || bad "the device node was replaced by the writer"
else
    skipped "a full device: cannot make a device node here (mknod c 1 7)"
fi
awk 'BEGIN { for (i = 0; i < 20; i++) for (j = 0; j < 20; j++) for (k = 0; k < 20; k++)
                 printf "v %g %g %g\n", -0.9 + i * 0.09, -0.9 + j * 0.09, -0.9 + k * 0.09;
             for (i = 1; i + 2 <= 8000; i += 3) printf "f %d %d %d\n", i, i + 1, i + 2 }' > grid.obj
"$CLI" bind grid.obj cage.obj -o grid.cgb -q --backend reference 2>/dev/null
fsize() { (trap '' XFSZ; ulimit -f 16; exec "$@"); }   # 16 KiB (bash counts 1024-byte blocks)
expect 4 "fs1.cgb failed: File too large .nothing was written" out/fs1.cgb -- \
    fsize "$CLI" bind grid.obj cage.obj -o out/fs1.cgb --backend reference -q
expect 4 "fs2.obj: File too large" out/fs2.obj -- \
    fsize "$CLI" deform grid.obj cage.obj deformed.obj -o out/fs2.obj --backend reference -q
expect 4 "fs3.obj: File too large" out/fs3.obj -- \
    fsize "$CLI" apply grid.cgb deformed.obj -o out/fs3.obj --backend reference -q
expect 4 "fs4.obj: File too large" out/fs4.obj -- \
    fsize "$CLI" apply grid.cgb deformed.obj --model grid.obj -o out/fs4.obj --backend reference -q
no_temporaries out
# an existing output is kept when the new one cannot be written
cp model.obj out/keep.obj
expect 4 "keep.obj: File too large" "" -- \
    fsize "$CLI" deform grid.obj cage.obj deformed.obj -o out/keep.obj --backend reference -q
cmp -s model.obj out/keep.obj && ok || bad "a failed write changed the existing output"
no_temporaries out
expect 4 "directory" "" -- "$CLI" bind model.obj cage.obj -o out
expect 4 "cannot|No such" "" -- "$CLI" apply m.cgb deformed.obj -o "$T/no/such/dir/x.obj"
[ -e "$T/no" ] && bad "a missing output directory was created" || ok
mkdir -p mnt
if [ "$(id -u)" = 0 ] && mount -t tmpfs -o size=16k cagedeform-robust "$T/mnt" 2>/dev/null; then
    MNT="$T/mnt"
    expect 4 "mnt/full.obj: No space left on device" mnt/full.obj -- \
        "$CLI" deform grid.obj cage.obj deformed.obj -o mnt/full.obj --backend reference -q
    expect 4 "mnt/full.cgb failed: No space left on device" mnt/full.cgb -- \
        "$CLI" bind grid.obj cage.obj -o mnt/full.cgb --backend reference -q
    [ -z "$(ls -A mnt)" ] && ok || bad "left in the full file system: $(ls -A mnt)"
    umount "$T/mnt" && MNT=""
else
    skipped "full file system: cannot mount a tmpfs here"
fi

# interrupt during a long animation: frames already written stay valid
if "$CLI" --help 2>&1 | grep -q animate; then
    cat > long.json <<'EOF'
{"frames": 400, "cage": "cage.obj", "models": [{"path": "grid.obj", "name": "m"}],
 "groups": [{"vertices": [0, 1]},
            {"vertices": [6, 7], "keys": [{"frame": 1, "translate": [0, 0, 0]},
                                          {"frame": 400, "translate": [0.5, 0.2, 1]}]}],
 "outputs": {"obj": "frames/m_{frame:04}.obj", "pc2": "m.pc2"}}
EOF
    "$CLI" animate long.json -o anim -q --backend reference >"$T/stdout" 2>"$T/stderr" &
    apid=$!
    for i in $(seq 200); do [ -n "$(ls anim/frames 2>/dev/null | head -1)" ] && break; sleep 0.05; done
    sleep 0.2
    kill -INT $apid 2>/dev/null
    wait $apid; arc=$?
    nframes=$(ls anim/frames 2>/dev/null | grep -c '\.obj$')
    if grep -qE "$SANITIZER" "$T/stderr"; then
        bad "animate interrupted: sanitizer report: $(grep -m1 -E "$SANITIZER" "$T/stderr")"
    elif [ "$nframes" = 400 ]; then
        skipped "interrupt: the animation finished before the signal ($arc)"
    elif [ "$arc" != 6 ]; then
        bad "animate interrupted: exit $arc, expected 6: $(head -c 300 "$T/stderr")"
    elif ! grep -q "interrupted after" "$T/stderr"; then
        bad "animate interrupted: no message: $(head -c 300 "$T/stderr")"
    else
        ok
    fi
    no_temporaries anim/frames
    badf=0
    for f in anim/frames/*.obj; do
        [ -e "$f" ] || continue
        "$CLI" check cage.obj "$f" 2>/dev/null | grep -q "of 8000 vertices" ||
            { badf=1; echo "  not a whole frame: $f" >&2; }
    done
    [ "$badf" = 0 ] && [ "$nframes" -gt 0 ] && ok || bad "interrupted animation: $nframes frames, some not whole"
    done_to=$(sed -n 's/.*frames 1 to \([0-9]*\) are complete.*/\1/p' "$T/stderr")
    if [ -n "$done_to" ]; then
        "$CLI" pc2-info anim/m.pc2 2>&1 | grep -q "$done_to samples" && ok ||
            bad "the point cache does not hold the $done_to complete frames: $("$CLI" pc2-info anim/m.pc2 2>&1)"
    fi
fi

echo "$pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
