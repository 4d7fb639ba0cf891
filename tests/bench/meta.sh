#!/usr/bin/env bash
# MetaImage load benchmark: the same 512x512x400 i16 head (rtp-phantom,
# 200 MiB, in /tmp, deleted afterwards) as NRRD raw, .mha, .mhd LIST
# (400 slice files), NRRD gzip and .mha zlib, each through
# `rtp-loader --load-only` (warm cache, best of 3): load_ms, wall time and
# peak RSS. Targets: .mha within 1.2x of the NRRD of its kind (both mapped,
# or both inflated once); the LIST within 2x of the raw NRRD (400 opens and
# a copy into one buffer, where the NRRD is mapped: 1.78x measured on 2 cores).
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
# shellcheck source=tests/bench/benchlib.sh
. "$(dirname "$0")/benchlib.sh"
root=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
B=${RTP_BIN:-$root/bin}
S=${RTP_BENCH_META_SIZES:-512x512x400}
T=$(mktemp -d /tmp/rtp-bench-meta.XXXXXX)
trap 'rm -rf "$T"' EXIT
now() { date +%s%N; }
ph() { "$B/rtp-phantom" --kind head --sizes "$S" --type i16 --quiet "$@"; }
ph --out "$T/v.nrrd" && ph --out "$T/v.mha" && ph --list --out "$T/vl.mhd" &&
    ph --gzip --out "$T/vz.nrrd" && ph --gzip --out "$T/vz.mha" || { fail "rtp-phantom"; exit 1; }
declare -A ms
printf '%-10s %10s %10s %10s\n' form load_ms wall_ms rss_MiB
for f in v.nrrd v.mha vl.mhd vz.nrrd vz.mha; do
    cat "$T"/"${f%.*}"* >/dev/null
    bench_load "$T/$f" "$T" || { fail "$f: rtp-loader --load-only ($BENCH_LOAD_ERR)"; continue; }
    ms[$f]=$BENCH_LOAD_NS
    printf '%-10s %10s %10d %10d\n' "$f" "$BENCH_LOAD_MS" $((BENCH_LOAD_NS / 1000000)) \
        $((BENCH_LOAD_RSS_KB / 1024))
done
for pair in "v.mha v.nrrd 1.2" "vl.mhd v.nrrd 2.0" "vz.mha vz.nrrd 1.2"; do
    set -- $pair
    [ -n "${ms[$1]:-}" ] && [ -n "${ms[$2]:-}" ] || continue
    r=$(awk -v a="${ms[$1]}" -v b="${ms[$2]}" 'BEGIN { printf "%.2f", a / b }')
    awk -v r="$r" -v t="$3" 'BEGIN { exit !(r <= t) }'
    ok $? "$1 loads in ${r}x the time of $2 (target <= $3x)"
done
exit $((tap_failed > 0))
