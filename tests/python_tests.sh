#!/bin/bash
# Python package tests: a fresh virtual environment under BUILD (python3 -m
# venv --system-site-packages, so numpy and pytest come from Debian's
# python3-numpy and python3-pytest), `pip install ./python` (bundles
# BUILD/libcagedeform.so), the pytest suite python/tests (results equal the
# CLI's deform, shapes and dtypes, errors, threads and the GIL), then the
# example examples/python/deform.py from that environment.  On a sanitizer
# build (make test-asan) both run with the library's AddressSanitizer and
# UBSan runtimes preloaded (python itself is not instrumented; leak checking
# is off, as the interpreter keeps its objects at exit).  Skipped with a
# message when python3, venv, numpy or pytest is missing (make deps installs
# them).  Ends with "N passed, N failed, N skipped".
BUILD=${1:-build}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT" || exit 2
ABS_BUILD="$(cd "$BUILD" && pwd)"
pass=0; fail=0; skip=0
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
echo "python tests"
done_() { echo "$pass passed, $fail failed, $skip skipped"; [ "$fail" = 0 ]; exit; }
skipped() { skip=$((skip+1)); echo "  skipped: python: $*" >&2; }
bad() { fail=$((fail+1)); echo "  FAIL python: $*" >&2; }
PY=${PYTHON:-/usr/bin/python3}
[ -x "$PY" ] || PY=$(command -v python3)
if [ -z "$PY" ]; then skipped "python3 is not installed (make deps)"; done_; fi
for m in venv ensurepip numpy pytest; do
    "$PY" -c "import $m" 2>/dev/null ||
        { skipped "$PY has no $m (make deps installs python3-venv python3-numpy python3-pytest)"; done_; }
done
# RUN: how pytest and the example are started (with the sanitizer runtimes on a sanitizer build)
RUN=()
if nm "$ABS_BUILD/libcagedeform.a" 2>/dev/null | grep -q '__asan_'; then
    runtimes=$(ldd "$ABS_BUILD/libcagedeform.so" 2>/dev/null | awk '/lib(asan|ubsan)\.so/ {print $3}' | tr '\n' ' ')
    if ! grep -q asan <<<"$runtimes"; then
        skipped "a sanitizer build whose libcagedeform.so does not link libasan: nothing to preload into python"; done_
    fi
    echo "  sanitizer build: preloading $runtimes"
    RUN=(env LD_PRELOAD="$runtimes" ASAN_OPTIONS=detect_leaks=0:abort_on_error=0
         UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1)
fi
VENV=$ABS_BUILD/venv
rm -rf "$VENV"
if ! "$PY" -m venv --system-site-packages "$VENV" >"$T/log" 2>&1; then
    bad "python3 -m venv: $(tail -c 800 "$T/log")"; done_; fi
if CAGEDEFORM_BUILD="$ABS_BUILD" "$VENV/bin/pip" install -q --no-build-isolation --disable-pip-version-check \
        "$ROOT/python" >"$T/log" 2>&1; then pass=$((pass+1)); else
    bad "pip install ./python: $(tail -c 1500 "$T/log")"; done_; fi
export CAGEDEFORM_CLI="$ABS_BUILD/cagedeform"
[ -d "$ROOT/../shared/data" ] && export CAGEDEFORM_SHARED_DATA="$ROOT/../shared/data"
# from another folder, so that the installed package is the one imported
(cd "$T" && "${RUN[@]}" "$VENV/bin/python" -m pytest -q -p no:cacheprovider -rs "$ROOT/python/tests") >"$T/pytest" 2>&1
rc=$?
summary=$(tail -n 1 "$T/pytest")
count() { grep -oE "[0-9]+ ($1)" <<<"$summary" | awk '{s += $1} END {print s + 0}'; }
p=$(count passed); f=$(count 'failed|errors?'); s=$(count skipped)
pass=$((pass + ${p:-0})); skip=$((skip + ${s:-0})); fail=$((fail + ${f:-0}))
grep -E '^SKIPPED' "$T/pytest" | sed 's/^/  /' >&2
if [ "$rc" != 0 ] && [ "${f:-0}" = 0 ]; then bad "pytest exited $rc: $(tail -c 1500 "$T/pytest")"; fi
[ "${f:-0}" != 0 ] && echo "$(grep -vE '^(SKIPPED|\.)' "$T/pytest" | tail -c 4000)" >&2
if "${RUN[@]}" "$VENV/bin/python" "$ROOT/examples/python/deform.py" "$T/example" >"$T/ex" 2>&1 \
        && grep -q '^frame 3: ' "$T/ex" && [ -s "$T/example/frame_3.obj" ]; then pass=$((pass+1)); else
    bad "examples/python/deform.py: $(tail -c 1500 "$T/ex")"; fi
done_
