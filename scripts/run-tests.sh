#!/usr/bin/env bash
# Runs rtpara's tests and prints one closing line "N passed, N failed, N skipped".
# Usage: run-tests.sh BINDIR PROG... -- SCRIPT...
# Every test prints TAP lines ("ok N - name", "not ok N - name", and
# "ok N - # SKIP why" for a check that cannot run here: tests/lib/tap.sh,
# tests/tap.h); a skip is neither a pass nor a failure. A test that exits
# non-zero without any "not ok" line counts as one failure, and so does one
# that prints no line at all.
set -u
bindir=$1; shift
progs=(); scripts=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do progs+=("$1"); shift; done
[ $# -gt 0 ] && shift
scripts=("$@")
root=$(cd "$(dirname "$0")/.." && pwd)
export RTP_ROOT=$root RTP_BIN=$root/$bindir
own_tmp=0
[ -z "${RTP_TMP:-}" ] && own_tmp=1
export RTP_TMP=${RTP_TMP:-$(mktemp -d /tmp/rtp-test.XXXXXX)}
mkdir -p "$RTP_TMP" || { echo "run-tests.sh: RTP_TMP=$RTP_TMP: cannot create it" >&2; exit 1; }
pass=0; fail=0; skipped=0
rm -f "$RTP_TMP/failures" "$RTP_TMP/skips"
# a TAP skip: "ok", an optional number, an optional description, then the
# directive "# SKIP" (any case)
skip_re='^ok [^#]*#[[:space:]]*[Ss][Kk][Ii][Pp]'
filter=${RTP_TEST_FILTER:-}
run_one() {
    local name=$1; shift
    [ -n "$filter" ] && [[ $name != *$filter* ]] && return
    local log=$RTP_TMP/$(echo "$name" | tr '/' '_').log
    local t0=$SECONDS
    "$@" >"$log" 2>&1
    local rc=$?
    local p f k
    k=$(grep -cE "$skip_re" "$log")
    p=$(($(grep -c '^ok ' "$log") - k)); f=$(grep -c '^not ok ' "$log")
    if [ $rc -ne 0 ] && [ "$f" -eq 0 ]; then f=1; echo "not ok - $name exited with status $rc" >>"$log"; fi
    if [ $((p + f + k)) -eq 0 ]; then f=1; echo "not ok - $name ran no test" >>"$log"; fi
    pass=$((pass + p)); fail=$((fail + f)); skipped=$((skipped + k))
    printf '%-44s %3d passed, %3d failed, %3d skipped %4ds\n' "$name" "$p" "$f" "$k" $((SECONDS - t0))
    [ "$k" -gt 0 ] && grep -E "$skip_re" "$log" | cut -c1-200 | sed "s|^|$name: |" >>"$RTP_TMP/skips"
    if [ "$f" -gt 0 ]; then
        grep '^not ok ' "$log" | cut -c1-200 | sed "s|^|$name: |" >>"$RTP_TMP/failures"
        grep -B3 -A12 '^not ok ' "$log" | head -60 | sed 's/^/    | /'
        [ $rc -ne 0 ] && tail -20 "$log" | sed 's/^/    | /'
    fi
}
for p in "${progs[@]}"; do
    if [ -n "${RTP_MEMCHECK:-}" ]; then
        run_one "$p" valgrind -q --error-exitcode=99 --leak-check=full \
            --suppressions="$root/tests/valgrind.supp" \
            --errors-for-leak-kinds=definite "$p"
    else
        run_one "$p" "$p"
    fi
done
for s in "${scripts[@]}"; do run_one "$s" bash "$s"; done
# the skipped checks, then the failed ones once more, last, where a log's
# tail shows them
if [ -s "$RTP_TMP/skips" ]; then
    echo "skipped checks:"
    head -40 "$RTP_TMP/skips" | sed 's/^/  /'
fi
if [ -s "$RTP_TMP/failures" ]; then
    echo "failed checks:"
    head -40 "$RTP_TMP/failures" | sed 's/^/  /'
fi
echo "$pass passed, $fail failed, $skipped skipped"
if [ $((pass + fail + skipped)) -eq 0 ]; then
    echo "run-tests.sh: no test ran${filter:+ (RTP_TEST_FILTER=$filter matches none)}" >&2
    exit 1
fi
# the logs stay for a failed run (named in the lines above); a passed run
# removes the scratch dir this script made
if [ "$fail" -eq 0 ]; then
    [ $own_tmp -eq 1 ] && [ -z "${RTP_KEEP:-}" ] && rm -rf "$RTP_TMP"
    exit 0
fi
echo "logs: $RTP_TMP" >&2
exit 1
