#!/bin/bash
# Documentation tests: every ```sh block of README.md and docs/*.md runs as
# shown (each page in a fresh directory holding the demo's geometry and a copy
# of examples/, `cagedeform` on PATH, HOME a temporary directory); blocks that
# use ../shared/data skip when it is absent.  `make demo` runs the demo,
# `make install`/`uninstall` install the BUILD build into the temporary HOME;
# the other make targets (test, bench, fuzz, ...) are what CI runs and are
# skipped here.  Then the command line's three descriptions cannot drift:
# every command and option of --help (and of each command's --help) is in
# docs/cli.md and the man page, and every option those name is in --help.
# Ends with "N passed, N failed, N skipped".
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT" || exit 2
case "$BUILD" in /*) ;; *) BUILD="$ROOT/$BUILD" ;; esac
CLI=$BUILD/cagedeform
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
pass=0; fail=0; skip=0
ok()   { pass=$((pass+1)); }
bad()  { fail=$((fail+1)); echo "  FAIL docs: $*" >&2; }
skipped() { skip=$((skip+1)); echo "  skipped: $*" >&2; }
echo "docs tests"
[ -x "$CLI" ] || { bad "$CLI missing (make all first)"; echo "$pass passed, $fail failed, $skip skipped"; exit 1; }

# --- the shell blocks of the pages
mkdir -p "$T/bin" "$T/base" "$T/home"
ln -s "$CLI" "$T/bin/cagedeform"
"$CLI" demo -o "$T/base/demo_out" -q >"$T/demo.log" 2>&1 || bad "cagedeform demo: $(tail -5 "$T/demo.log")"
cp -r examples "$T/base/examples"
SAN=""
if nm "$BUILD/libcagedeform.a" 2>/dev/null | grep -q '__asan_'; then SAN="-fsanitize=address,undefined"; fi
cat >"$T/shims.sh" <<SHIMS
make() {
    case "\${1:-all}" in
    demo) cagedeform demo -o demo_out -q ;;
    install|uninstall) command make -C "$ROOT" -s --no-print-directory BUILD="$BUILD" -o "$BUILD/libcagedeform.a" \\
        -o "$BUILD/libcagedeform.so" -o "$BUILD/cagedeform" "\$@" >/dev/null ;;
    *) echo "docs test: not run here: make \$*" ;;
    esac
}
cc() { command cc $SAN "\$@"; }
SHIMS
blocks() { # PAGE: writes $T/blocks/N.sh, one per sh block, with the line it starts on
    rm -rf "$T/blocks" && mkdir -p "$T/blocks"
    awk -v dir="$T/blocks" '
        /^```sh$/ { n++; f = sprintf("%s/%02d.sh", dir, n); print "# line " NR + 1 > f; inblk = 1; next }
        inblk && /^```$/ { inblk = 0; close(f); next }
        inblk { print > f }' "$1"
}
for page in README.md docs/*.md; do
    blocks "$page"
    ls "$T/blocks"/*.sh >/dev/null 2>&1 || continue
    W=$T/run/$(echo "$page" | tr / _)/repo
    mkdir -p "$W" && cp -rl "$T/base/demo_out" "$T/base/examples" "$W/"
    if [ -d "$ROOT/../shared" ]; then ln -s "$(cd "$ROOT/../shared" && pwd)" "$W/../shared"; fi
    for b in "$T/blocks"/*.sh; do
        where="$page:$(sed -n '1s/# line //p' "$b")"
        if grep -q '\.\./shared/data' "$b" && [ ! -d "$W/../shared/data" ]; then
            skipped "$where: needs ../shared/data"; continue
        fi
        if (cd "$W" && HOME=$T/home PATH="$T/bin:$PATH" bash -c "set -eo pipefail; . '$T/shims.sh'; . '$b'") \
            >"$T/out" 2>&1; then ok; else bad "$where: the shell block fails: $(tail -c 800 "$T/out")"; fi
    done
done

# --- the README's speed table is written by bench/bench_headline between its
# markers, from a run's results, and nothing else of the page changes
marks=$(grep -c -e '^<!-- bench_headline: begin -->$' -e '^<!-- bench_headline: end -->$' README.md)
[ "$marks" = 2 ] && ok || bad "README.md needs the two bench_headline markers once each (found $marks lines)"
if [ -x "$BUILD/bench_headline" ]; then
    mkdir -p "$T/hl"
    cat >"$T/hl/results.json" <<'JSON'
{"run": {"mode": "full", "date": "2026-01-02 03:04 UTC", "load_start": "0.1 0.2 0.3"},
 "limits": [{"cpu": "Test CPU", "cores": 2, "isa": "AVX2", "opencl_platform": "x, PoCL 9.8+debian", "fma_gflops": 300,
             "read_gbs": 30}],
 "cases": [{"case": "dragon-44", "label": "Dragon", "points": 437645,
            "bind": {"mpairs_s": {"median": 500}, "reference_mpairs_s": 5, "autovec_mpairs_s": 250,
                     "fraction_of_fma_peak": 0.5}}],
 "peers": []}
JSON
    cp README.md "$T/hl/README.md"
    "$BUILD/bench_headline" "$T/hl" "$T/hl/README.md" >/dev/null 2>&1 && ok || bad "bench_headline failed on a fixture"
    row='| bind, Dragon (437,645 points) | 500 M pairs/s = 50% of the FMA peak | gcc-vectorised C: 250 M pairs/s '
    row+='(scalar double reference: 5) | 2.00x (100x) |'
    grep -qF "$row" \
        "$T/hl/README.md" && grep -qF '2026-01-02 03:04 UTC' "$T/hl/README.md" && ok ||
        bad "bench_headline did not write the fixture's figures"
    outside() { sed '/^<!-- bench_headline: begin -->$/,/^<!-- bench_headline: end -->$/d' "$1"; }
    cmp -s <(outside README.md) <(outside "$T/hl/README.md") && ok ||
        bad "bench_headline changed README outside its markers"
    sed -i '/bench_headline: end/d' "$T/hl/README.md"
    "$BUILD/bench_headline" "$T/hl" "$T/hl/README.md" >/dev/null 2>&1
    [ $? = 2 ] && ok || bad "bench_headline accepted a README without its end marker"
else
    skipped "$BUILD/bench_headline not built"
fi

# --- --help, the man page and docs/cli.md agree
help=$("$CLI" --help 2>&1)
man_text=$(sed 's/\\-/-/g; s/\\f[BIRP]//g' docs/cagedeform.1)
cli_md=$(cat docs/cli.md)
commands=$(echo "$help" | grep -oE '^  cagedeform [a-z][a-z0-9-]*' | awk '{print $2}' | sort -u)
options=$(echo "$help" | grep -oE -- '--[a-z][a-z0-9-]*' | sort -u)
[ -n "$commands" ] && [ -n "$options" ] && ok || bad "no commands or options found in --help"
missing_md=""; missing_man=""
for c in $commands; do
    grep -qE "^cagedeform $c( |$)" <<<"$cli_md" || missing_md="$missing_md $c"
    grep -qF -- "$c" <<<"$man_text" || missing_man="$missing_man $c"
done
for o in $options; do
    grep -qF -- "$o" <<<"$cli_md" || missing_md="$missing_md $o"
    grep -qF -- "$o" <<<"$man_text" || missing_man="$missing_man $o"
done
[ -z "$missing_md" ] && ok || bad "in --help but not in docs/cli.md:$missing_md"
[ -z "$missing_man" ] && ok || bad "in --help but not in the man page:$missing_man"
# options the pages name that --help does not know (pkg-config's and make's own are not the CLI's)
unknown=""
for o in $( { grep -oE -- '--[a-z][a-z0-9-]*' <<<"$cli_md"; grep -oE -- '--[a-z][a-z0-9-]*' <<<"$man_text"; } |
        sort -u); do
    case "$o" in --static|--libs|--cflags|--help|--version) continue ;; esac
    grep -qxF -- "$o" <<<"$options" || unknown="$unknown $o"
done
[ -z "$unknown" ] && ok || bad "named in docs/cli.md or the man page but not in --help:$unknown"
# each command's --help is the same text, exit 0
for c in $commands; do
    out=$("$CLI" "$c" --help 2>&1) && [ "$out" = "$help" ] && ok ||
        bad "cagedeform $c --help differs from cagedeform --help"
done
echo "$pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
