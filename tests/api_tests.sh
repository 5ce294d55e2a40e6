#!/bin/bash
# API tests run as programs: tests/programs/short_cage (deformed cages shorter
# than the bound one: CD_ERR_ARGUMENT from all five evaluate functions, no
# output written) under valgrind memcheck, which must see no invalid read.
# Without valgrind (or on a sanitizer build, where the sanitizer checks the
# same reads) the program runs alone and the valgrind check is skipped with a
# message.  Ends with "N passed, N failed, N skipped".
BUILD=${1:-build}
cd "$(dirname "$0")/.." || exit 2
pass=0; fail=0; skip=0
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
echo "api tests"
prog=$BUILD/short_cage
if [ ! -x "$prog" ]; then
    echo "  FAIL api: $prog is missing (make all)" >&2; fail=$((fail+1))
else
    if "$prog" >"$T/out" 2>"$T/err"; then pass=$((pass+1)); else
        fail=$((fail+1)); echo "  FAIL api: short_cage: $(head -c 1500 "$T/err")" >&2; fi
    if nm "$prog" 2>/dev/null | grep -q '__asan_'; then
        skip=$((skip+1))
        echo "  skipped: valgrind on short_cage: a sanitizer build (AddressSanitizer checks the reads)" >&2
    elif ! command -v valgrind >/dev/null; then
        skip=$((skip+1))
        echo "  skipped: valgrind is not installed (apt-get install valgrind; make deps installs it)" >&2
    elif valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite "$prog" \
            >"$T/vout" 2>"$T/verr"; then
        if grep -q 'Invalid read' "$T/verr"; then fail=$((fail+1)); echo "  FAIL api: $(head -c 1500 "$T/verr")" >&2
        else pass=$((pass+1)); fi
    else
        fail=$((fail+1)); echo "  FAIL api: valgrind short_cage: $(head -c 2000 "$T/verr")" >&2
    fi
fi
echo "$pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
