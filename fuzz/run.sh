#!/bin/bash
# Builds the libFuzzer harnesses with clang (-fsanitize=fuzzer,address,undefined)
# and runs each for a bounded time.  Exits non-zero on any crash, leak,
# sanitizer report or harness finding (the input is saved under
# build/fuzz/artifacts/TARGET/).
#
#   bash fuzz/run.sh [SECONDS] [TARGET...]     (make fuzz FUZZ_SECONDS=60)
#
# TARGET is obj, handles, bindfile, handle_bindfile, scene or pc2 (default: all
# that build).  The seeds are fuzz/corpus/TARGET/; each run works on a copy
# under build/fuzz/corpus/TARGET/, so the repository is not changed.  With
# FUZZ_MERGE=1 the new inputs that add coverage are merged (minimised) back
# into fuzz/corpus/TARGET/.  FUZZ_BUILD_ONLY=1 builds and stops.  CLANG and
# CLANGXX pick the compilers (default clang, clang++).
set -uo pipefail
cd "$(dirname "$0")/.." || exit 2
SECS=${1:-${FUZZ_SECONDS:-60}}
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(obj handles bindfile handle_bindfile scene pc2)
CLANG=${CLANG:-clang}
CLANGXX=${CLANGXX:-clang++}
B=build/fuzz
SAN="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer"

command -v "$CLANG" >/dev/null ||
    { echo "fuzz: $CLANG not found (apt-get install clang libclang-rt-14-dev)" >&2; exit 2; }

# clang has no quadmath.h of its own (src/mvc/reference.c uses __float128): GCC's
GCCINC=$(gcc -print-file-name=include 2>/dev/null)
QUAD=""
[ -n "$GCCINC" ] && [ -f "$GCCINC/quadmath.h" ] && QUAD="-idirafter $GCCINC"

# The library, instrumented for coverage (no fuzzer main) and sanitizers.
echo "fuzz: building the library with $CLANG"
make -s BUILD=$B CC="$CLANG $QUAD" CXX="$CLANGXX" OPT=-O1 SAN="-fsanitize=fuzzer-no-link $SAN" \
    $B/libcagedeform-internal.a ||
    { echo "fuzz: library build failed" >&2; exit 2; }

CPPFLAGS="-Iinclude -Isrc -I. -I/usr/include/suitesparse -D_POSIX_C_SOURCE=200809L -DCL_TARGET_OPENCL_VERSION=120"
LIBS="-lOpenCL -lcholmod -lsuitesparseconfig -lcjson -lpng -lquadmath -lm -lpthread"
# target -> extra sources (front-end files that are not in the library)
declare -A EXTRA=([obj]="" [handles]="cli/handles.c cli/input.c" [bindfile]="" [handle_bindfile]="" \
    [scene]="cli/scene.c cli/input.c" \
    [pc2]="cli/pc2.c cli/outputs.c")

built=()
for t in "${TARGETS[@]}"; do
    src=fuzz/fuzz_$t.c
    if [ ! -f "$src" ]; then echo "fuzz: no harness $src" >&2; exit 2; fi
    missing=""
    for e in ${EXTRA[$t]}; do [ -f "$e" ] || missing="$missing $e"; done
    if [ -n "$missing" ]; then echo "fuzz: $t skipped:$missing not present"; continue; fi
    mkdir -p $B/obj/fuzz
    objs=()
    ok=1
    for f in "$src" ${EXTRA[$t]}; do
        o=$B/obj/fuzz/$(basename "${f%.c}").o
        "$CLANG" $CPPFLAGS -std=c99 -Wall -Wextra -g -O1 -fsanitize=fuzzer-no-link $SAN -c "$f" -o "$o" ||
            { ok=0; break; }
        objs+=("$o")
    done
    if [ $ok = 1 ] && "$CLANGXX" -fsanitize=fuzzer $SAN -o $B/fuzz_$t "${objs[@]}" $B/libcagedeform-internal.a \
        $LIBS; then
        built+=("$t")
    else
        echo "fuzz: building fuzz_$t failed" >&2
        exit 2
    fi
done
[ -n "${FUZZ_BUILD_ONLY:-}" ] && { echo "fuzz: built ${built[*]}"; exit 0; }

failed=0
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
for t in "${built[@]}"; do
    work=$B/corpus/$t art=$B/artifacts/$t
    rm -rf "$work" "$art"
    mkdir -p "$work" "$art"
    [ -d fuzz/corpus/$t ] && cp fuzz/corpus/$t/* "$work"/ 2>/dev/null
    dict=()
    [ -f fuzz/$t.dict ] && dict=(-dict=fuzz/$t.dict)
    echo "fuzz: $t for ${SECS}s ($(ls "$work" | wc -l) seeds)"
    log=$B/fuzz_$t.log
    $B/fuzz_$t "$work" "${dict[@]}" -max_total_time="$SECS" -timeout=20 -rss_limit_mb=2560 \
        -max_len=65536 -print_final_stats=1 -artifact_prefix="$art/" >"$log" 2>&1
    rc=$?
    grep -E '^stat::(number_of_executed_units|peak_rss_mb)|^#[0-9]+ +DONE' "$log" | sed "s/^/fuzz: $t: /"
    arts=$(ls "$art" 2>/dev/null | wc -l)
    if [ $rc != 0 ] || [ "$arts" != 0 ] ||
        grep -qE 'ERROR: (AddressSanitizer|LeakSanitizer)|runtime error:|FINDING' "$log"; then
        echo "fuzz: $t: FAILED (exit $rc, $arts artifact(s) in $art); log $log:" >&2
        grep -E -A25 'ERROR: |runtime error:|FINDING|==ERROR' "$log" | head -60 >&2
        failed=1
    else
        echo "fuzz: $t: no finding ($(ls "$work" | wc -l) inputs in the working corpus)"
        if [ -n "${FUZZ_MERGE:-}" ]; then
            mkdir -p fuzz/corpus/$t
            $B/fuzz_$t -merge=1 fuzz/corpus/$t "$work" >>"$log" 2>&1 &&
                echo "fuzz: $t: corpus now $(ls fuzz/corpus/$t | wc -l) files"
        fi
    fi
done
[ $failed = 0 ] && echo "fuzz: all targets ran without a finding (${built[*]})"
exit $failed
