#!/bin/bash
# The house rules that a reader relies on (CONTRIBUTING.md): no function of
# the library or the command line over 120 lines, no source line over 120
# columns (C, C++, OpenCL, the shell scripts and the Makefile), and, where
# the formatter the tree is kept with is installed (clang-format 14,
# `make format-deps`), every C/C++ file as `make format` leaves it.  Each
# check names the file and line at fault.
# Ends with "N passed, N failed, N skipped".
cd "$(dirname "$0")/.." || exit 2
pass=0; fail=0; skip=0
ok()  { pass=$((pass+1)); }
bad() { fail=$((fail+1)); echo "  FAIL style: $*" >&2; }
skipped() { skip=$((skip+1)); echo "  skipped: $*" >&2; }
echo "style tests"

sources=$(git ls-files '*.c' '*.h' '*.cpp' '*.cl' 2>/dev/null)
[ -n "$sources" ] || sources=$(find src cli include kernels tests bench fuzz examples -name '*.[ch]' -o -name '*.cpp' \
    -o -name '*.cl' 2>/dev/null)
[ -n "$sources" ] && ok || bad "no sources found"

# functions: the house style puts a function's braces in column 0 (.clang-format)
long_functions=$(git ls-files 'src/*.c' 'src/*.cpp' 'cli/*.c' 'kernels/*.cl' 2>/dev/null | xargs awk '
    FNR == 1 { start = 0 }
    /^\{/ { start = FNR; name = prev }
    /^\}/ && start { n = FNR - start + 1; if (n > 120) print FILENAME ":" start ": " n " lines: " name; start = 0 }
    !/^[ \t]*$/ { prev = $0 }')
[ -z "$long_functions" ] && ok || bad "functions over 120 lines:
$long_functions"

long_lines=$(echo "$sources" | xargs awk 'length > 120 { print FILENAME ":" FNR ": " length " columns" }')
[ -z "$long_lines" ] && ok || bad "lines over 120 columns:
$long_lines"

# the same column limit for the shell: every script with a .sh suffix or a shell shebang on its first line
# (.ci/run, the sbatch scripts), and the Makefile
scripts=$(git ls-files -z 2>/dev/null | xargs -0 awk 'FNR == 1 { if (FILENAME ~ /(^|\/)Makefile$|\.sh$/ || /^#!.*sh/)
    print FILENAME; nextfile }')
[ -n "$scripts" ] || scripts=$(find . -path './build*' -prune -o -type f \( -name '*.sh' -o -name '*.sbatch' \
    -o -name Makefile -o -path ./.ci/run \) -print 2>/dev/null)
echo "$scripts" | grep -qx 'tests/style_tests.sh' && ok || bad "the shell scripts were not found (tests/style_tests.sh)"
long_script_lines=$(echo "$scripts" | xargs awk 'length > 120 { print FILENAME ":" FNR ": " length " columns" }')
[ -z "$long_script_lines" ] && ok || bad "shell lines over 120 columns:
$long_script_lines"

# the formatter: only the version the tree is formatted with (others format differently)
version=$(clang-format --version 2>/dev/null | sed -n 's/.*clang-format version \([0-9]*\)\..*/\1/p')
if [ "$version" = 14 ]; then
    unformatted=""
    for f in $(git ls-files '*.c' '*.h' '*.cpp'); do
        clang-format --dry-run --Werror "$f" >/dev/null 2>&1 || unformatted="$unformatted $f"
    done
    [ -z "$unformatted" ] && ok || bad "not formatted (make format):$unformatted"
elif [ -n "$version" ]; then
    skipped "clang-format $version is installed; the tree is formatted with clang-format 14 (make format-check in CI)"
else
    skipped "clang-format is not installed (make format-deps; CI runs make format-check)"
fi

echo "$pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
