#!/bin/bash
# Hostile environments and aliased paths (README "Robustness", "Output
# files"): no output may replace what it should not, no limit may kill the
# process without a word.  Each case checks the exit code, the message, and
# that nothing is left behind (no output, no temporary) or destroyed (inputs,
# device nodes compared before and after).  Device nodes are made here with
# mknod in the scratch folder (never the real /dev).  Ends with
# "N passed, N failed, N skipped".
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
CLI="$ROOT/$BUILD/cagedeform"
T=$(mktemp -d "${TMPDIR:-/tmp}/cagedeform-hostile-XXXXXX")
trap 'rm -rf "$T"' EXIT
pass=0; fail=0; skip=0
ok()   { pass=$((pass+1)); }
bad()  { fail=$((fail+1)); echo "  FAIL hostile: $*" >&2; }
skipped() { skip=$((skip+1)); echo "  skipped: $*" >&2; }
SANITIZER='ERROR: AddressSanitizer|ERROR: LeakSanitizer|runtime error:|UndefinedBehaviorSanitizer'

# expect CODE PATTERN OUT -- command...: exit code, message (extended regex,
# on stderr+stdout), and OUT (if not "") absent with no OUT.tmp.* beside it
expect() {
    local code=$1 pattern=$2 out=$3; shift 4
    "$@" >"$T/stdout" 2>"$T/stderr"; local rc=$?
    local why=""
    if grep -qE "$SANITIZER" "$T/stderr"; then why="sanitizer: $(grep -m1 -E "$SANITIZER" "$T/stderr")"
    elif [ "$rc" -ge 124 ] && [ "$rc" != "$code" ]; then why="killed or timed out ($rc): $(head -c 300 "$T/stderr")"
    elif [ "$rc" != "$code" ]; then why="exit $rc, expected $code: $(head -c 400 "$T/stderr")"
    elif [ -n "$pattern" ] && ! grep -qiE -- "$pattern" "$T/stderr" "$T/stdout"; then
        why="message lacks /$pattern/: $(head -c 400 "$T/stderr")"
    elif [ -n "$out" ] && ls -d "$out" "$out".tmp.* >/dev/null 2>&1; then
        why="left $(ls -d "$out" "$out".tmp.* 2>/dev/null | tr '\n' ' ')"
    fi
    if [ -z "$why" ]; then ok; else bad "$(basename "$1") ${*:2} -> $why"; fi
}
same() { cmp -s "$1" "$2" && ok || bad "$3: $1 changed"; }
no_temporaries() {
    if find "$1" -name '*.tmp.*' 2>/dev/null | grep -q .; then
        bad "temporaries left in $1: $(find "$1" -name '*.tmp.*' | head -3)"
    else
        ok
    fi
}
is_char() { [ -c "$1" ] && ok || bad "$2: the device node $1 was replaced ($(ls -l "$1" 2>&1))"; }

echo "hostile environment tests"
[ -x "$CLI" ] || { echo "no $CLI: build first" >&2; echo "0 passed, 1 failed"; exit 1; }
cd "$T" || exit 2
ASAN=""; ldd "$CLI" 2>/dev/null | grep -q libasan && ASAN=1

V=$(printf 'v %s\n' "-1 -1 -1" "1 -1 -1" "1 1 -1" "-1 1 -1" "-1 -1 1" "1 -1 1" "1 1 1" "-1 1 1")
F=$(printf 'f %s\n' "1 3 2" "1 4 3" "5 6 7" "5 7 8" "1 2 6" "1 6 5" "4 8 7" "4 7 3" "1 5 8" "1 8 4" "2 3 7" "2 7 6")
printf '%s\n%s\n' "$V" "$F" > cage.obj
{ echo "$V" | awk '{print $1, $2*0.5, $3*0.5, $4*0.5}'; echo "$F"; } > model.obj
{ echo "$V" | awk '{print $1, $2*1.2, $3*1.1, $4}'; echo "$F"; } > deformed.obj
awk 'BEGIN { for (i = 0; i < 20; i++) for (j = 0; j < 20; j++) for (k = 0; k < 20; k++)
                 printf "v %g %g %g\n", -0.9 + i * 0.09, -0.9 + j * 0.09, -0.9 + k * 0.09;
             for (i = 1; i + 2 <= 8000; i += 3) printf "f %d %d %d\n", i, i + 1, i + 2 }' > grid.obj
printf '0 0 0 0\n7 1.5 1.5 1.5\n' > handles.txt
"$CLI" bind model.obj cage.obj -o m.cgb -q --backend reference 2>/dev/null ||
    { echo "cannot bind" >&2; echo "0 passed, 1 failed"; exit 1; }
"$CLI" bind grid.obj cage.obj -o grid.cgb -q --backend reference 2>/dev/null
cp cage.obj cage.orig; cp model.obj model.orig
G='"groups": [{"vertices": [0, 1]}, {"vertices": [6, 7], "keys": [{"frame": 1, "translate": [0, 0, 0]}, '
G+='{"frame": 4, "translate": [0.5, 0.2, 1]}]}]'
HEAD='"frames": 4, "cage": "cage.obj", "models": [{"path": "model.obj", "name": "m"}]'
scene() { printf '{%s, %s, "outputs": {%s}}' "$HEAD" "$G" "$2" > "$1"; }

# ---------------------------------------------------------------- device nodes
# a private /dev/null (c 1 3): written in place by every writer, never replaced
if mknod nul c 1 3 2>/dev/null; then
    expect 0 "" "" -- "$CLI" render model.obj -o nul -q;                                   is_char nul render
    expect 0 "" "" -- "$CLI" bind model.obj cage.obj -o nul -q --backend reference;        is_char nul bind
    expect 0 "" "" -- "$CLI" apply m.cgb deformed.obj -o nul -q --backend reference;       is_char nul apply
    expect 0 "" "" -- "$CLI" cage cage.obj handles.txt -o nul -q;                          is_char nul cage
    ln -s nul nul_link
    expect 0 "" "" -- "$CLI" render model.obj -o nul_link -q
    is_char nul "render via a link"
    [ -L nul_link ] && ok || bad "the link to the device was replaced"
    scene s_nul.json '"pc2": "nul"'
    expect 0 "" "" -- "$CLI" animate s_nul.json -q --backend reference;                    is_char nul "animate pc2"
    # two outputs on one character device are allowed (nothing is replaced)
    expect 0 "" "" -- "$CLI" deform model.obj cage.obj deformed.obj -o nul --autocage-output nul -q --backend reference
else
    skipped "device nodes: mknod is not allowed here"
fi
if mknod blk b 7 200 2>/dev/null; then
    expect 4 "blk: it is a block device" "" -- "$CLI" render model.obj -o blk
    expect 4 "blk: it is a block device" "" -- "$CLI" bind model.obj cage.obj -o blk --backend reference
    [ -b blk ] && ok || bad "the block device node was replaced"
else
    skipped "block device node: mknod is not allowed here"
fi
# a FIFO: written in place as a stream (a reader takes it); refused where a PC2 needs offsets
mkfifo fifo
cat fifo > fifo.got & rpid=$!
expect 0 "" "" -- timeout 60 "$CLI" render model.obj -o fifo -q
wait $rpid
[ -p fifo ] && [ "$(head -c 4 fifo.got | od -An -c | tr -d ' ')" = "211PNG" ] && ok ||
    bad "render into a FIFO: $(ls -l fifo fifo.got)"
scene s_fifo.json '"pc2": "fifo"'
expect 4 "fifo: it is a FIFO" "" -- timeout 20 "$CLI" animate s_fifo.json -q --backend reference
expect 3 "fifo: not a regular file .a FIFO" "" -- timeout 20 "$CLI" pc2-info fifo
expect 3 "fifo: not a regular file" x.pc2 -- timeout 20 "$CLI" pc2-merge x.pc2 fifo
# PoCL crashes on a negative or huge thread count: refused before any OpenCL call
expect 4 "POCL_MAX_PTHREAD_COUNT=-1 is not a thread count" "" -- env POCL_MAX_PTHREAD_COUNT=-1 "$CLI" devices
expect 4 "POCL_MAX_PTHREAD_COUNT=65536 is not a thread count" o.obj -- \
    env POCL_MAX_PTHREAD_COUNT=65536 "$CLI" deform model.obj cage.obj deformed.obj -o o.obj
# what a command prints must reach its reader
expect 4 "cannot write the standard output" "" -- sh -c '"$0" --help > /dev/full' "$CLI"
expect 4 "cannot write the standard output" "" -- sh -c '"$0" check cage.obj >&-' "$CLI"
# inputs are regular files: a FIFO is not waited on (no writer: its open would block), a device not read
expect 3 "fifo: not a regular file .a FIFO" "" -- timeout 20 "$CLI" check fifo
expect 3 "fifo: not a regular file" o.obj -- timeout 20 "$CLI" deform model.obj fifo deformed.obj -o o.obj
expect 3 "fifo: not a regular file" o.obj -- timeout 20 "$CLI" apply fifo deformed.obj -o o.obj
expect 3 "fifo: not a regular file" o.obj -- timeout 20 "$CLI" cage cage.obj fifo -o o.obj
expect 3 "fifo: not a regular file" "" -- timeout 20 "$CLI" animate fifo
expect 3 "/dev/zero: not a regular file .a character device" o.obj -- timeout 20 "$CLI" cage cage.obj /dev/zero -o o.obj
expect 4 "cannot read \.: it is a directory" o.obj -- timeout 20 "$CLI" apply . deformed.obj -o o.obj
[ -p fifo ] && ok || bad "the FIFO was replaced"

# ---------------------------------------------------------------- aliasing on the command line
mkdir -p o out
expect 2 "-o .\./cage.obj. and the cage .cage.obj. are the same file" "" -- "$CLI" bind model.obj cage.obj -o ./cage.obj
same cage.obj cage.orig "bind -o ./cage.obj"
expect 2 "the same file" "" -- "$CLI" deform model.obj cage.obj deformed.obj -o "$T//o/../model.obj"
same model.obj model.orig "deform -o .../o/../model.obj"
ln cage.obj hard.obj
expect 2 "-o .hard.obj. and the cage .cage.obj. are the same file" "" -- "$CLI" bind model.obj cage.obj -o hard.obj
ln -s cage.obj soft.obj
expect 2 "-o .soft.obj. and the cage" "" -- "$CLI" deform model.obj cage.obj deformed.obj -o soft.obj
[ -L soft.obj ] && same cage.obj cage.orig "deform -o link-to-cage" || bad "the link was replaced"
cp model.obj o/x.obj
expect 2 "-o .o//x.obj. and --model .o/\./x.obj. are the same file" "" -- \
    "$CLI" apply m.cgb deformed.obj --model o/./x.obj -o o//x.obj
same o/x.obj model.orig "apply -o = --model"
expect 2 "--autocage-output .*the same file" "" -- \
    "$CLI" deform model.obj --autocage 20 deformed.obj -o o/a.obj --autocage-output ./o/a.obj
[ -e o/a.obj ] && bad "deform wrote o/a.obj" || ok
expect 2 "-o .\./model.obj. and the first input .model.obj." "" -- "$CLI" render model.obj -o ./model.obj
same model.obj model.orig "render -o = input"
expect 2 "the same file" "" -- "$CLI" autocage model.obj -o ./model.obj
expect 2 "the handle file .handles.txt.*same file|same file.*handles.txt" "" -- \
    "$CLI" cage cage.obj handles.txt -o ./handles.txt
cp handles.txt handles_kept.txt
expect 2 "-o .handles.txt. and the handle file .handles.txt. are the same file" "" -- \
    "$CLI" bind model.obj cage.obj --handles handles.txt -o handles.txt --backend reference
same handles.txt handles_kept.txt "bind --handles H -o H"
expect 2 "-o names no file" "" -- "$CLI" deform model.obj cage.obj deformed.obj -o ''
expect 2 "names no file" "" -- "$CLI" pc2-merge '' handles.txt
# a symbolic link output is written through: the link stays, its target is replaced
cp model.obj target.obj; ln -s target.obj out_link.obj
expect 0 "" "" -- "$CLI" apply m.cgb deformed.obj -o out_link.obj -q --backend reference
[ -L out_link.obj ] && ! cmp -s target.obj model.orig && ok ||
    bad "the link output was not written through: $(ls -l out_link.obj)"
ln -s no-such-dir/x.obj dangling.obj
expect 4 "dangling.obj: it is a symbolic link to a missing file" "" -- "$CLI" apply m.cgb deformed.obj -o dangling.obj
[ -L dangling.obj ] && [ ! -e no-such-dir ] && ok || bad "the dangling link was followed or replaced"

# ---------------------------------------------------------------- aliasing in scenes
for spec in 'o/./m.pc2|"pc2": "o/./m.pc2", "cage_pc2": "o//m.pc2"' \
            'o//m_1.obj|"pc2": "o/m_1.obj", "obj": "o//m_{frame:1}.obj"' \
            'frame pattern|"obj": "o/a{frame:1}1.obj", "cage_obj": "o/a1{frame:1}.obj"' \
            'frame 11|"obj": "o/{frame:1}1.obj", "cage_obj": "o/1{frame:1}.obj"'; do
    what=${spec%%|*}; scene s_alias.json "${spec#*|}"
    sed -i 's/"frames": 4/"frames": 12/' s_alias.json
    # the scene reader refuses equal patterns itself ("writes too"); other spellings are compared as files
    expect 3 "are the same file: one output would replace the other|which outputs.[a-z_0-9]+ writes too" "" -- \
        "$CLI" animate s_alias.json -o sa -q
    [ -e sa ] && bad "scene aliasing ($what): animate made sa/" || ok
done
scene s_self.json '"pc2": "s_self.json"'
cp s_self.json s_self.orig
expect 3 "outputs.pc2 .s_self.json. and the scene file .s_self.json. are the same file" "" -- \
    "$CLI" animate s_self.json -q
same s_self.json s_self.orig "animate onto its scene file"
scene s_cage.json '"obj": "cage{frame:1}.obj"'
sed -i 's/"cage": "cage.obj"/"cage": "cage1.obj"/' s_cage.json; cp cage.obj cage1.obj
expect 3 "outputs.obj for frame 1 .*cage1.obj.* and cage .*are the same file" "" -- "$CLI" animate s_cage.json -q
same cage1.obj cage.orig "animate onto its cage"
"$CLI" animate "$(scene s_ok.json '"pc2": "ok/m.pc2"'; echo s_ok.json)" -q --backend reference
cp ok/m.pc2 ok/keep.pc2
cp cage.obj cage_r.obj; sed 's/"cage": "cage.obj"/"cage": "cage_r.obj"/' s_ok.json > s_r.json
expect 2 "render: -o .\./cage_r.obj. and the scene's cage .*are the same file" "" -- \
    "$CLI" render s_r.json -o ./cage_r.obj
same cage_r.obj cage.orig "render a scene onto its cage"
expect 2 "the merged cache .*ok/\./m.pc2.* and a part .*are the same file" "" -- "$CLI" pc2-merge ok/./m.pc2 ok/m.pc2
same ok/m.pc2 ok/keep.pc2 "pc2-merge onto a part"

# ---------------------------------------------------------------- file-size limit (SIGXFSZ is not ignored here)
fsize() { local k=$1; shift; (ulimit -f "$k"; exec "$@"); }
expect 4 "fs1.cgb failed: File too large" out/fs1.cgb -- \
    fsize 16 "$CLI" bind grid.obj cage.obj -o out/fs1.cgb --backend reference -q
expect 4 "fs2.obj: File too large" out/fs2.obj -- \
    fsize 16 "$CLI" apply grid.cgb deformed.obj -o out/fs2.obj --backend reference -q
cat > long.json <<'EOF'
{"frames": 60, "cage": "cage.obj", "models": [{"path": "grid.obj", "name": "m"}],
 "groups": [{"vertices": [0, 1]},
            {"vertices": [6, 7], "keys": [{"frame": 1, "translate": [0, 0, 0]},
                                          {"frame": 60, "translate": [0.5, 0.2, 1]}]}],
 "outputs": {"pc2": "fsa/m.pc2"}}
EOF
expect 4 "File too large" fsa/m.pc2 -- fsize 1024 "$CLI" animate long.json -q --backend reference
expect 4 "File too large" o/fs.png -- fsize 16 "$CLI" render grid.obj -o o/fs.png --size 2000x2000
no_temporaries "$T"
# OpenCL: PoCL writes its kernel cache and temporaries (about 1.5 MiB) under the same limit
if [ -z "$ASAN" ] && "$CLI" devices 2>/dev/null | grep -q "Portable Computing Language"; then
    mkdir -p pocl_cold pocl_warm
    # bind always builds a kernel (apply may evaluate on the host)
    expect 4 "file-size limit .ulimit -f 16 KiB.*--backend reference" out/fs3.cgb -- \
        env POCL_CACHE_DIR="$T/pocl_cold" bash -c \
            "ulimit -f 16; exec \"$CLI\" bind model.obj cage.obj -o out/fs3.cgb -q"
    POCL_CACHE_DIR="$T/pocl_warm" "$CLI" animate long.json -o warm -q >/dev/null 2>&1
    expect 4 "File too large" fsb/m.pc2 -- env POCL_CACHE_DIR="$T/pocl_warm" bash -c \
        "ulimit -f 3072; exec \"$CLI\" animate long.json -o fsb -q"
    no_temporaries "$T/fsb"
else
    skipped "file-size limit with OpenCL: needs PoCL (and no ASan)"
fi
# PoCL's cache folder cannot be written: a temporary cache, a warning, the run works
echo x > afile
before=$(ls -d /tmp/cagedeform-pocl-* 2>/dev/null | wc -l)
expect 0 "warning: PoCL's kernel cache folder cannot be written .*afile/sub.*temporary" "" -- \
    env POCL_CACHE_DIR="$T/afile/sub" "$CLI" apply m.cgb deformed.obj -o out/pc.obj -q
[ -s out/pc.obj ] && ok || bad "no output with an unwritable PoCL cache"
[ "$(ls -d /tmp/cagedeform-pocl-* 2>/dev/null | wc -l)" = "$before" ] && ok || bad "the temporary PoCL cache was left"

# ---------------------------------------------------------------- address-space limit, repeated
# (a hang or an abort is intermittent)
if [ -z "$ASAN" ]; then
    for i in 1 2 3 4 5; do
        expect 4 "address.space" out/as.obj -- \
            timeout 60 bash -c "ulimit -v 300000; exec \"$CLI\" apply m.cgb deformed.obj -o out/as.obj -q"
        ref="deform model.obj cage.obj deformed.obj -o out/as_ref.obj -q --backend reference"
        expect 0 "" "" -- timeout 60 bash -c "ulimit -v 200000; exec \"$CLI\" $ref"
    done
else
    skipped "address-space limits: not under AddressSanitizer (it maps terabytes of shadow memory)"
fi

# ---------------------------------------------------------------- headers and frame numbers
pc2() { # FILE POINTS START RATE SAMPLES [DATA_SAMPLES]: a header and zero samples
    { printf 'POINTCACHE2\0'; perl -e 'print pack("l<l<f<f<l<", 1, @ARGV)' -- "$2" "$3" "$4" "$5"; } > "$1"
    head -c $(( 12 * $2 * ${6:-$5} )) /dev/zero >> "$1"
}
# 2^30 points x 1431655766 samples x 12 wraps to 2^33 bytes in 64 bits: a sparse file of that size
pc2 wrap.pc2 1073741824 1 1 1431655766 0; truncate -s $(( 32 + (1 << 33) )) wrap.pc2
expect 3 "wrap.pc2: bad counts in the header: 1073741824 points x 1431655766 samples" "" -- "$CLI" pc2-info wrap.pc2
expect 3 "wrap.pc2: bad counts" mw.pc2 -- "$CLI" pc2-merge mw.pc2 wrap.pc2
pc2 neg.pc2 -5 1 1 2 0 2>/dev/null; expect 3 "neg.pc2: bad counts" "" -- "$CLI" pc2-info neg.pc2
pc2 a.pc2 2 1000000 1 10; pc2 gap.pc2 2 1000011 1 5; pc2 over.pc2 2 1000009 1 5; pc2 next.pc2 2 1000010 1 5
msg="a.pc2 ends at frame 1000009, gap.pc2 starts at frame 1000011"
expect 3 "$msg: frames are missing in between .1000010 to 1000010" mg.pc2 -- \
    "$CLI" pc2-merge mg.pc2 a.pc2 gap.pc2
expect 3 "over.pc2 starts at frame 1000009, but a.pc2 covers frames 1000000 to 1000009: the parts overlap" mo.pc2 -- \
    "$CLI" pc2-merge mo.pc2 over.pc2 a.pc2
expect 0 "" "" -- "$CLI" pc2-merge mn.pc2 next.pc2 a.pc2 -q
"$CLI" pc2-info mn.pc2 | grep -q "15 samples, start frame 1000000, .*frames 1000000 to 1000014" && ok ||
    bad "merge near 1e6: $("$CLI" pc2-info mn.pc2)"
pc2 c.pc2 2 16777210 1 7; pc2 d.pc2 2 16777218 1 2
msg="next part would have to start at frame 16777217, which PC2's 32-bit float start frame cannot hold"
expect 3 "$msg .* 2\^24 = 16777216" md.pc2 -- \
    "$CLI" pc2-merge md.pc2 c.pc2 d.pc2
printf '{"start": 16777217, "frames": 3, "cage": "cage.obj", "models": [%s], %s, %s}' \
    '{"path": "model.obj", "name": "m"}' "$G" '"outputs": {"pc2": "big/m.pc2"}' |
    sed 's/"frame": 1,/"frame": 16777217,/; s/"frame": 4,/"frame": 16777219,/' > s_start.json
if "$CLI" animate s_start.json -q --backend reference >/dev/null 2>"$T/stderr" || grep -q "start" "$T/stderr"; then
    expect 3 "frame 16777217 cannot start a point cache: .*2\^24 = 16777216" big -- \
        "$CLI" animate s_start.json -q --backend reference
else
    skipped "a scene starting at frame 16777217: $(head -c 200 "$T/stderr")"
fi
# bind file counts: bounded before any product is formed
cp m.cgb huge.cgb; printf '\xff\xff\xff\x3f\x00\x00\x00\x00\x00\x00\x00\x01' |
    dd of=huge.cgb bs=1 seek=16 conv=notrunc status=none
expect 3 "huge.cgb: implausible counts" out/h.obj -- "$CLI" apply huge.cgb deformed.obj -o out/h.obj

# ---------------------------------------------------------------- points too far for their weights
# (from ~1e150 cage diagonals the double formula had overflowed: NaN weights written without a word)
{ echo "$V" | awk 'NR == 2 {print $1, $2*1e200, $3, $4; next} {print $1, $2*0.5, $3*0.5, $4*0.5}'; echo "$F"; } \
    > far.obj
for be in opencl reference; do
    expect 3 "bind far.obj: point 1 .*cage diagonals from the cage" out/far.cgb -- \
        "$CLI" bind far.obj cage.obj -o out/far.cgb -q --backend $be
done
expect 3 "bind far.obj: point 1 .*cage diagonals from the cage" out/far.obj -- \
    "$CLI" deform far.obj cage.obj cage.obj -o out/far.obj

# ---------------------------------------------------------------- results that overflow float
{ echo "$V" | awk '{print $1, $2*1e300, $3*1e300, $4*1e300}'; echo "$F"; } > huge.obj
expect 3 "vertex 0 of the deformed model is not finite .coordinate x overflows float" out/inf.obj -- \
    "$CLI" apply m.cgb huge.obj -o out/inf.obj
expect 3 "vertex 0 of the deformed model is not finite" out/inf2.obj -- \
    "$CLI" deform model.obj cage.obj huge.obj -o out/inf2.obj
printf '{%s, "groups": [{"vertices": [0, 1]}, {"vertices": [6, 7], "keys": [%s]}], %s}' "$HEAD" \
    '{"frame": 1, "translate": [0, 0, 0]}, {"frame": 4, "translate": [1e39, 1e39, 1e39]}' \
    '"outputs": {"pc2": "inf/m.pc2", "obj": "inf/m_{frame}.obj"}' > s_over.json
for e in direct affine; do
    msg="frame [0-9]+ failed: vertex [0-9]+ of model m is not finite .coordinate [xyz] overflows float"
    expect 3 "$msg" inf/m.pc2 -- \
        "$CLI" animate s_over.json -q --evaluation $e --backend reference
    grep -rl "inf" inf 2>/dev/null | grep -q . && bad "an output holds inf" || ok
done

# ---------------------------------------------------------------- signals
cat > hup.json <<'EOF'
{"frames": 400, "cage": "cage.obj", "models": [{"path": "grid.obj", "name": "m"}],
 "groups": [{"vertices": [0, 1]},
            {"vertices": [6, 7], "keys": [{"frame": 1, "translate": [0, 0, 0]},
                                          {"frame": 400, "translate": [0.5, 0.2, 1]}]}],
 "outputs": {"obj": "frames/m_{frame:04}.obj", "pc2": "m.pc2"}}
EOF
"$CLI" animate hup.json -o hup -q --backend reference >"$T/stdout" 2>"$T/stderr" &
apid=$!
for i in $(seq 400); do [ -n "$(ls hup/frames 2>/dev/null | head -1)" ] && break; sleep 0.05; done
kill -HUP $apid 2>/dev/null
wait $apid; arc=$?
nframes=$(ls hup/frames 2>/dev/null | grep -c '\.obj$')
if [ "$nframes" = 400 ]; then skipped "SIGHUP: the animation finished first"
elif [ "$arc" = 6 ] && grep -q "interrupted after" "$T/stderr"; then ok
else bad "SIGHUP: exit $arc: $(head -c 300 "$T/stderr")"; fi
no_temporaries hup
done_to=$(sed -n 's/.*frames 1 to \([0-9]*\) are complete.*/\1/p' "$T/stderr")
[ -z "$done_to" ] || "$CLI" pc2-info hup/m.pc2 2>&1 | grep -q "$done_to samples" && ok ||
    bad "after SIGHUP the cache does not hold the $done_to frames"
# the output folder removed while animate runs: a true message, nothing claimed that is not there
"$CLI" animate hup.json -o gone -q --backend reference >"$T/stdout" 2>"$T/stderr" &
apid=$!
for i in $(seq 400); do [ -n "$(ls gone/frames 2>/dev/null | head -1)" ] && break; sleep 0.05; done
mv gone gone.removed   # the folder disappears at once (rm -r races with the writers)
wait $apid; arc=$?
rm -rf gone.removed
if [ "$arc" = 0 ]; then skipped "removed output folder: the animation finished first"
else
    [ "$arc" = 4 ] && ok || bad "removed output folder: exit $arc: $(head -c 300 "$T/stderr")"
    if grep -oE -- "--frames [0-9]+:[0-9]+" "$T/stderr" | awk -F'[ :]' '$2 > $3 {b=1} END {exit !b}'; then
        bad "removed output folder: an impossible rerun range: $(grep -- --frames "$T/stderr")"
    else ok; fi
    grep -qE "rerun with --frames 1:400|continue with --frames [0-9]+:400|no frame was completed" "$T/stderr" && ok ||
        bad "removed output folder: no rerun advice: $(head -c 400 "$T/stderr")"
    [ -e gone ] && [ -n "$(find gone -name '*.tmp.*')" ] && bad "temporaries left in gone" || ok
fi

# ---------------------------------------------------------------- long names
n252=$(printf 'n%.0s' $(seq 248)).obj; n255=$(printf 'n%.0s' $(seq 251)).obj; p255=$(printf 'p%.0s' $(seq 251)).pc2
expect 0 "" "" -- "$CLI" apply m.cgb deformed.obj -o "$n252" -q --backend reference
[ -s "$n252" ] && ok || bad "a 252-character name was not written"
expect 0 "" "" -- "$CLI" deform model.obj cage.obj deformed.obj -o "$n255" -q --backend reference
expect 0 "" "" -- "$CLI" bind model.obj cage.obj -o "${n255%.obj}.cgb" -q --backend reference
expect 0 "" "" -- "$CLI" render model.obj -o "${n255%.obj}.png" -q
expect 0 "" "" -- "$CLI" animate "$(scene s_long.json "\"pc2\": \"$p255\""; echo s_long.json)" -q --backend reference
[ -s "$p255" ] && ok || bad "a 255-character PC2 name was not written"
expect 0 "" "" -- "$CLI" pc2-merge "x$(printf 'q%.0s' $(seq 250)).pc2" "$p255" -q
no_temporaries "$T"

# ---------------------------------------------------------------- readers agree
"$CLI" cage cage.obj handles.txt -o h_lf.obj -q
printf '\xef\xbb\xbf# handles\r\n0 0 0 0\r\n7 1.5 1.5 1.5\r\n' > h_bom.txt
printf '0 0 0 0\r7 1.5 1.5 1.5\r' > h_cr.txt
printf '\xef\xbb\xbf0 0 0 0\n7 1.5 1.5 1.5' > h_noeol.txt
for h in h_bom h_cr h_noeol; do
    expect 0 "" "" -- "$CLI" cage cage.obj $h.txt -o $h.obj -q
    same $h.obj h_lf.obj "cage from $h.txt (same handles as LF)"
done
printf '0 0 0 0\r\r9 1 1 1\r' > h_crline.txt
expect 3 "h_crline.txt:3: handle index 9 is out of range" "" -- "$CLI" cage cage.obj h_crline.txt -o out/hcr.obj
awk 'BEGIN { srand(7); for (i = 0; i < 60; i++)
                 printf "v %.6f %.6f %.6f\n", rand() - 0.5, rand() - 0.5, 2 * (rand() - 0.5) }' > cloud.obj
expect 0 "cloud_cage.obj: [0-9]+ triangles" "" -- \
    "$CLI" autocage cloud.obj -o cloud_cage.obj --resolution 24 --triangles 60 -q
expect 0 "valid cage" "" -- "$CLI" check cloud_cage.obj
expect 2 "--triangles needs a triangle count from 12 to 10000000, not '100000000'" "" -- \
    "$CLI" autocage cloud.obj -o x.obj --triangles 100000000
expect 2 "--triangles needs a triangle count from 12 to 10000000" "" -- \
    "$CLI" autocage cloud.obj -o x.obj --triangles 11

# ---------------------------------------------------------------- nothing destroyed
same cage.obj cage.orig "the cage"
same model.obj model.orig "the model"
no_temporaries "$T"
echo "$pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
