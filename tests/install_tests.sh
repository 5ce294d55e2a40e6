#!/bin/bash
# Install tests: `make install` into temporary prefixes (PREFIX, and DESTDIR
# staging), pkg-config (shared and --static), examples/embed.c built against
# the installed copy and run, the header from C++ (g++ -Wall -Wextra -Werror)
# and C99 -pedantic, the man page against --help, `make uninstall`, and the
# example under valgrind memcheck (reference backend; skipped without
# valgrind or on a sanitizer build).  Ends with "N passed, N failed, N skipped".
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT" || exit 2
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
pass=0; fail=0; skip=0
ok()   { pass=$((pass+1)); }
bad()  { fail=$((fail+1)); echo "  FAIL install: $*" >&2; }
skipped() { skip=$((skip+1)); echo "  skipped: $*" >&2; }
check() { local what=$1; shift; if "$@" >"$T/log" 2>&1; then ok; else bad "$what: $(tail -c 1500 "$T/log")"; fi; }

echo "install tests"
VERSION=$(sed -n 's/^#define CAGEDEFORM_VERSION_\(MAJOR\|MINOR\|PATCH\) \([0-9]*\).*/\2/p' include/cagedeform.h |
    paste -sd.)
MAKE_ARGS=(-s --no-print-directory BUILD="$BUILD")

# A sanitizer build needs the same flags to link an executable against it.
SAN=""
if nm "$BUILD/libcagedeform.a" 2>/dev/null | grep -q '__asan_'; then SAN="-fsanitize=address,undefined"; fi

# --- make install only copies once the build is up to date
if make -q "${MAKE_ARGS[@]}" lib "$BUILD/cagedeform" 2>/dev/null; then ok; else
    bad "the $BUILD build is not up to date (run make first): install would rebuild"; fi
if make -n "${MAKE_ARGS[@]}" install PREFIX="$T/p" | grep -qE '^(cc|gcc|c\+\+|g\+\+|ar) '; then
    bad "make -n install would compile: $(make -n "${MAKE_ARGS[@]}" install PREFIX="$T/p" | head -3)"; else ok; fi

# The installs below never rebuild (-o): a build made with other flags (the
# sanitizer build) must not be relinked without them if a source changed.
MAKE_ARGS+=(-o "$BUILD/libcagedeform.a" -o "$BUILD/libcagedeform.so" -o "$BUILD/cagedeform")

# --- install into PREFIX
P=$T/prefix
check "make install PREFIX=$P" make "${MAKE_ARGS[@]}" install PREFIX="$P"
for f in include/cagedeform.h lib/libcagedeform.a "lib/libcagedeform.so.$VERSION" lib/pkgconfig/cagedeform.pc \
         share/doc/cagedeform/examples/embed.c share/doc/cagedeform/examples/python/deform.py \
         bin/cagedeform share/man/man1/cagedeform.1; do
    [ -f "$P/$f" ] && ok || bad "$f not installed"
done
# the Slurm scripts (docs/farm.md), executable, beside each other
for f in submit.sh animate.sbatch merge.sbatch; do
    [ -x "$P/share/doc/cagedeform/examples/slurm/$f" ] && ok || bad "examples/slurm/$f not installed executable"
done
"$P/share/doc/cagedeform/examples/slurm/submit.sh" --help 2>&1 | grep -q 'job array' && ok ||
    bad "installed submit.sh --help"
# the soname: .so.MAJOR, and .so.0.MINOR before 1.0 (each 0.x minor release changes the ABI)
SOVERSION=${VERSION%%.*}
[ "$SOVERSION" = 0 ] && SOVERSION=$(echo "$VERSION" | cut -d. -f1,2)
for l in libcagedeform.so libcagedeform.so.$SOVERSION; do
    [ "$(readlink "$P/lib/$l")" = "libcagedeform.so.$VERSION" ] && ok ||
        bad "lib/$l is not a link to libcagedeform.so.$VERSION"
done
soname=$(readelf -d "$P/lib/libcagedeform.so.$VERSION" 2>/dev/null | sed -n 's/.*(SONAME).*\[\(.*\)\].*/\1/p')
[ "$soname" = "libcagedeform.so.$SOVERSION" ] && ok || bad "soname is '$soname', expected libcagedeform.so.$SOVERSION"
for f in include/cagedeform.h lib/pkgconfig/cagedeform.pc share/man/man1/cagedeform.1 lib/libcagedeform.a; do
    [ "$(stat -c %a "$P/$f")" = 644 ] && ok || bad "$f has mode $(stat -c %a "$P/$f")"
done
"$P/bin/cagedeform" --version 2>&1 | grep -qF "$VERSION" && ok || bad "installed cagedeform --version lacks $VERSION"

# --- every function the header declares is in both libraries
decl=$(gcc -E -P -x c include/cagedeform.h | grep -oE '[ *]cd_[a-z0-9_]+ *\(' | tr -d ' *(' | sort -u)
for lib in "$P/lib/libcagedeform.so.$VERSION" "$P/lib/libcagedeform.a"; do
    if [ "${lib##*.}" = a ]; then defined=$(nm --defined-only "$lib" 2>/dev/null | awk '$2 == "T" {print $3}' | sort -u)
    else defined=$(nm -D --defined-only "$lib" | awk '$2 == "T" {sub(/@.*/, "", $3); print $3}' | sort -u); fi
    missing=$(comm -23 <(echo "$decl") <(echo "$defined") | tr '\n' ' ')
    [ -z "$missing" ] && ok || bad "declared in cagedeform.h but not defined in $(basename "$lib"): $missing"
done
# the CLI uses only the public API: its objects call no other cd_ function but
# the library's output-path and input-file rules, which it links itself (Makefile CLI_SHARED_OBJ)
shared=$(nm --defined-only "$BUILD"/obj/src/core/output_path.o "$BUILD"/obj/src/core/input_file.o 2>/dev/null |
    awk '$2 == "T" {print $3}')
[ -n "$shared" ] && ok || bad "$BUILD/obj/src/core/output_path.o and input_file.o define no function"
cli_private=$(nm -u "$BUILD"/obj/cli/*.o 2>/dev/null | awk '{print $2}' | grep '^cd_' | sort -u |
    comm -23 - <(printf '%s\n' $decl $shared | sort -u) | tr '\n' ' ')
[ -z "$cli_private" ] && ok || bad "the CLI calls functions that are not in cagedeform.h: $cli_private"
# symbol hygiene: every global symbol either library defines (functions, data,
# weak C++ template instances) is declared in the header; the shared library's
# version node (type A) is no symbol of the code
exported() { # LIBRARY
    if [ "${1##*.}" = a ]; then nm --defined-only --extern-only "$1" 2>/dev/null | awk 'NF == 3 {print $3}'
    else nm -D --defined-only --extern-only "$1" | awk 'NF == 3 && $2 != "A" {sub(/@.*/, "", $3); print $3}'; fi
}
for lib in "$P/lib/libcagedeform.so.$VERSION" "$P/lib/libcagedeform.a"; do
    internal=$(comm -13 <(echo "$decl") <(exported "$lib" | sort -u) | head -20 | tr '\n' ' ')
    [ -z "$internal" ] && ok || bad "$(basename "$lib") defines global symbols that are not in the header: $internal"
done
[ "$(exported "$P/lib/libcagedeform.a" | wc -l)" -gt 0 ] && ok || bad "nm lists no symbol of libcagedeform.a"

# --- pkg-config
export PKG_CONFIG_PATH="$P/lib/pkgconfig"
[ "$(pkg-config --modversion cagedeform)" = "$VERSION" ] && ok ||
    bad "pkg-config --modversion: $(pkg-config --modversion cagedeform 2>&1)"
# only the project's include folder (not cJSON's, libpng's or OpenCL's)
cflags=$(pkg-config --cflags cagedeform)
[ "$(echo $cflags)" = "-I$P/include" ] && ok || bad "--cflags is '$cflags', expected only -I$P/include"
libs=$(pkg-config --libs cagedeform)
[[ "$libs" == *"-L$P/lib"* && "$libs" == *-lcagedeform* && "$libs" != *-lcholmod* ]] && ok || bad "--libs: $libs"
slibs=$(pkg-config --static --libs cagedeform)
for l in -lcagedeform -lcholmod -lOpenCL -lstdc++ -lm; do
    [[ " $slibs " == *" $l "* ]] && ok || bad "--static --libs lacks $l: $slibs"
done

# --- the installed example against the installed copy: shared and static.  The
# shared one is built exactly as documented (no rpath or LD_LIBRARY_PATH by
# hand: the .pc's Libs has the rpath) and runs below with LD_LIBRARY_PATH unset.
EX=$P/share/doc/cagedeform/examples/embed.c
cmp -s "$EX" "$ROOT/examples/embed.c" && ok || bad "the installed example differs from examples/embed.c"
unset LD_LIBRARY_PATH
cd "$T" || exit 2
check "build examples/embed.c (shared)" cc -std=c99 -Wall -Wextra -Werror -pedantic $SAN "$EX" -o embed_shared \
    $(pkg-config --cflags --libs cagedeform)
readelf -d embed_shared 2>/dev/null | grep -q 'NEEDED.*libcagedeform\.so\.' && ok ||
    bad "embed_shared does not use the shared library"
check "build examples/embed.c (static)" cc -std=c99 -Wall -Wextra -Werror -pedantic $SAN "$EX" -o embed_static \
    $(pkg-config --cflags cagedeform) \
        $(pkg-config --static --libs cagedeform | sed 's/-lcagedeform\b/-l:libcagedeform.a/')
readelf -d embed_static 2>/dev/null | grep -q 'libcagedeform' && bad "embed_static needs libcagedeform.so" || ok

# expected: the rest points at frame 0; the top face rises 0.5 per frame
check_output() { # FILE
    awk -v ver="$VERSION" '
        NR == 1 { if ($0 != "cagedeform " ver " (header " ver ")") { print "bad first line: " $0; bad = 1 } next }
        $1 == "frame" { n++; f = $2; i = $4 + 0; x[f, i] = $5; y[f, i] = $6; z[f, i] = $7; next }
        { print "unexpected line: " $0; bad = 1 }
        function near(a, b) { d = a - b; return d < 1e-5 && d > -1e-5 }
        END {
            split("0 0 0 0.5 0 0.5 -0.5 0.5 0.9 0.2 -0.3 -0.8", r, " ")
            if (n != 16) { print n " position lines, expected 16"; bad = 1 }
            for (i = 0; i < 4; i++)
                if (!near(x[0, i], r[3*i+1]) || !near(y[0, i], r[3*i+2]) || !near(z[0, i], r[3*i+3])) {
                    print "frame 0 point " i " moved: " x[0, i] " " y[0, i] " " z[0, i]; bad = 1 }
            for (f = 1; f < 4; f++)
                if (!near(z[f, 0], 0.5 * f)) { print "frame " f " point 0 z = " z[f, 0] ", expected " 0.5 * f; bad = 1 }
            exit bad }' "$1"
}
have_opencl=0
"$P/bin/cagedeform" devices 2>/dev/null | grep -q '^0: ' && have_opencl=1
for kind in shared static; do
    for backend in reference opencl; do
        [ "$backend" = opencl ] && [ "$have_opencl" = 0 ] &&
            { skipped "no OpenCL device for embed_$kind opencl"; continue; }
        # POCL_KERNEL_CACHE=0: PoCL compiles the kernels afresh, so what the
        # compiler may print (warnings) would show up here
        if POCL_KERNEL_CACHE=0 ./embed_$kind $backend >"out_${kind}_$backend" 2>"err_${kind}_$backend"; then ok; else
            bad "embed_$kind $backend exited $?: $(head -c 600 "err_${kind}_$backend")"; continue; fi
        [ -s "err_${kind}_$backend" ] &&
            bad "embed_$kind $backend wrote to stderr: $(head -c 600 "err_${kind}_$backend")" || ok
        check "embed_$kind $backend output" check_output "out_${kind}_$backend"
    done
done
cmp -s out_shared_reference out_static_reference && ok || bad "shared and static example outputs differ"
if [ -f out_shared_opencl ]; then
    diff_max=$(paste -d' ' out_shared_reference out_shared_opencl |
        awk '$1 == "frame" {for (i = 5; i <= 7; i++) {d = $i - $(i + 7); if (d < 0) d = -d; if (d > m) m = d}}
             END {print m + 0}')
    awk -v d="$diff_max" 'BEGIN {exit !(d < 1e-4)}' && ok || bad "example: reference and OpenCL differ by $diff_max"
fi

# --- the header from C++ and from strict C
check "g++ -Wall -Wextra -Werror tests/cxx_header_check.cpp" g++ -Wall -Wextra -Werror $SAN \
    "$ROOT/tests/cxx_header_check.cpp" -o cxx_check $(pkg-config --cflags --libs cagedeform) -Wl,-rpath,"$P/lib"
check "C++ program using the header runs" ./cxx_check
printf '#include <cagedeform.h>\n' >h.cpp
check "header in C++98 -pedantic" g++ -std=c++98 -Wall -Wextra -Werror -pedantic -fsyntax-only \
    $(pkg-config --cflags cagedeform) h.cpp
printf '#include <cagedeform.h>\nint main(void) { return cd_version() == 0; }\n' >h.c
check "header in C99 -pedantic, first include" cc -std=c99 -Wall -Wextra -Werror -pedantic -Wstrict-prototypes \
    -fsyntax-only $(pkg-config --cflags cagedeform) h.c

# --- docs/embedding.md "The example" shows examples/embed.c as it is
cd "$ROOT" || exit 2
awk '/^## The example/ {e = 1} e && /^```c$/ {c = 1; next} c && /^```$/ {exit} c' docs/embedding.md >"$T/doc_embed.c"
cmp -s "$T/doc_embed.c" examples/embed.c && ok || bad "the example in docs/embedding.md differs from examples/embed.c"
cd "$T" || exit 2

# --- the man page documents every command and option of --help
help=$("$P/bin/cagedeform" --help 2>&1)
man_text=$(sed 's/\\-/-/g' "$P/share/man/man1/cagedeform.1")
words=$( { echo "$help" | grep -oE '^  cagedeform [a-z][a-z0-9-]*' | awk '{print $2}'
           echo "$help" | grep -oE -- '--[a-z][a-z0-9-]*'
           echo "$help" | grep -oE '^ +-[a-z],' | tr -d ' ,'; } | sort -u)
undocumented=""
for w in $words; do grep -qF -- "$w" <<<"$man_text" || undocumented="$undocumented $w"; done
[ -z "$undocumented" ] && ok || bad "in --help but not in the man page:$undocumented"
if command -v groff >/dev/null; then
    check "man page renders without warnings" bash -c \
        "groff -man -ww -z '$P/share/man/man1/cagedeform.1' 2>&1 | (! grep .)"
fi

# --- DESTDIR staging, then uninstall
cd "$ROOT" || exit 2
S=$T/stage
check "make install DESTDIR=$S PREFIX=/opt/cagedeform" make "${MAKE_ARGS[@]}" install DESTDIR="$S" \
    PREFIX=/opt/cagedeform
grep -qx 'prefix=/opt/cagedeform' "$S/opt/cagedeform/lib/pkgconfig/cagedeform.pc" && ok ||
    bad "staged .pc has $(grep prefix= "$S/opt/cagedeform/lib/pkgconfig/cagedeform.pc")"
ls "$S" 2>/dev/null | grep -qvx opt && bad "DESTDIR install wrote outside PREFIX: $(ls "$S")" || ok
cd "$T" || exit 2
check "build the example against the DESTDIR copy (PKG_CONFIG_SYSROOT_DIR)" env PKG_CONFIG_SYSROOT_DIR="$S" \
    PKG_CONFIG_PATH="$S/opt/cagedeform/lib/pkgconfig" bash -c \
    "cc -std=c99 $SAN '$EX' -o embed_staged \$(pkg-config --cflags --libs cagedeform)"
check "run the example from the DESTDIR copy" env LD_LIBRARY_PATH="$S/opt/cagedeform/lib" ./embed_staged reference
cd "$ROOT" || exit 2
check "make uninstall" make "${MAKE_ARGS[@]}" uninstall DESTDIR="$S" PREFIX=/opt/cagedeform
left=$(find "$S" -type f -o -type l)
[ -z "$left" ] && ok || bad "make uninstall left: $left"

# --- valgrind memcheck on the example (reference backend: PoCL leaks inside valgrind)
cd "$T" || exit 2
if [ -n "$SAN" ]; then
    skipped "valgrind on the example: this is a sanitizer build (valgrind runs in make test)"
elif ! command -v valgrind >/dev/null; then
    skipped "valgrind is not installed (apt-get install valgrind)"
else
    for kind in shared static; do
        if valgrind -q --leak-check=full --show-leak-kinds=definite,indirect,possible \
            --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=1 \
            ./embed_$kind reference >"vg_out_$kind" 2>"vg_$kind"; then ok; else
            bad "valgrind embed_$kind reference: $(head -c 2000 "vg_$kind")"; fi
        cmp -s "vg_out_$kind" out_shared_reference && ok || bad "embed_$kind output differs under valgrind"
    done
fi

echo "$pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
