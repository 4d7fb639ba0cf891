#!/usr/bin/env bash
# Replays every saved fuzz corpus (tests/fuzz/corpus/NAME/) through its
# target without libFuzzer: $RTP_BIN/fuzz-replay-NAME for each target.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
root=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
bin=${RTP_BIN:-$root/bin}
export RTP_TMP=${RTP_TMP:-/tmp}
n=0
for src in "$root"/tests/fuzz/fuzz_*.c; do
    name=$(basename "$src" .c); name=${name#fuzz_}
    exe=$bin/fuzz-replay-$name
    corpus=$root/tests/fuzz/corpus/$name
    if [ ! -x "$exe" ]; then fail "fuzz $name: $exe not built"; continue; fi
    if [ ! -d "$corpus" ]; then fail "fuzz $name: no corpus $corpus"; continue; fi
    "$exe" "$corpus" || fail "fuzz $name replay exited $?"
    n=$((n + 1))
done
[ "$n" -gt 0 ] || fail "no fuzz targets found"
