#!/bin/bash
# Runs the unit tests and the CLI, install, scene CLI, robustness, API, Python, hostile-environment,
# documentation, timing-line, streaming and style suites; the last line is "all: N passed, N failed, N skipped".
BUILD=${1:-build}
cd "$(dirname "$0")/.." || exit 2
out=$(mktemp)
"$BUILD/test_runner" 2>&1 | tee "$out"
unit_rc=${PIPESTATUS[0]}
bash tests/cli_tests.sh "$BUILD" 2>&1 | tee -a "$out"
cli_rc=${PIPESTATUS[0]}
bash tests/install_tests.sh "$BUILD" 2>&1 | tee -a "$out"
install_rc=${PIPESTATUS[0]}
bash tests/cli_scene_tests.sh "$BUILD" 2>&1 | tee -a "$out"
scene_rc=${PIPESTATUS[0]}
bash tests/robust_tests.sh "$BUILD" 2>&1 | tee -a "$out"
robust_rc=${PIPESTATUS[0]}
bash tests/api_tests.sh "$BUILD" 2>&1 | tee -a "$out"
api_rc=${PIPESTATUS[0]}
bash tests/python_tests.sh "$BUILD" 2>&1 | tee -a "$out"
python_rc=${PIPESTATUS[0]}
bash tests/hostile_tests.sh "$BUILD" 2>&1 | tee -a "$out"
hostile_rc=${PIPESTATUS[0]}
bash tests/stream_tests.sh "$BUILD" 2>&1 | tee -a "$out"
stream_rc=${PIPESTATUS[0]}
bash tests/style_tests.sh 2>&1 | tee -a "$out"
style_rc=${PIPESTATUS[0]}
bash tests/docs_tests.sh "$BUILD" 2>&1 | tee -a "$out"
docs_rc=${PIPESTATUS[0]}
bash tests/timings_tests.sh "$BUILD" 2>&1 | tee -a "$out"
timings_rc=${PIPESTATUS[0]}
p=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$out" | awk '{s+=$1} END {print s+0}')
f=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$out" | awk '{s+=$3} END {print s+0}')
k=$(grep -E '^[0-9]+ passed, [0-9]+ failed' "$out" | sed -n 's/.*, \([0-9]*\) skipped.*/\1/p' |
    awk '{s+=$1} END {print s+0}')
rm -f "$out"
if [ "$unit_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi   # a crash counts as a failure
if [ "$cli_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$install_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$scene_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$robust_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$api_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$python_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$hostile_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$stream_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$style_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$docs_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
if [ "$timings_rc" != 0 ] && [ "$f" = 0 ]; then f=1; fi
echo "all: $p passed, $f failed, $k skipped"
[ "$f" = 0 ]
