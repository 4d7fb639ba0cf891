#!/usr/bin/env bash
# Runs one libFuzzer target (built by `make fuzz`) for SECONDS (default 60)
# on a scratch copy of its corpus; new inputs land in build/fuzz/NAME.new/
# and crashers in build/fuzz/ (copy the interesting ones, fixed, into
# tests/fuzz/corpus/NAME/).
set -eu
name=$1; secs=${2:-60}
root=$(cd "$(dirname "$0")/../.." && pwd)
exe=$root/build/fuzz/$name
[ -x "$exe" ] || { echo "run.sh: $exe missing: make fuzz" >&2; exit 2; }
new=$root/build/fuzz/$name.new; mkdir -p "$new"
export RTP_TMP=${RTP_TMP:-$(mktemp -d)}
cd "$root/build/fuzz"
"$exe" -max_total_time="$secs" -max_len=8192 -rss_limit_mb=1024 \
    -timeout=10 "$new" "$root/tests/fuzz/corpus/$name"
