#!/usr/bin/env bash
# tests/raycaster/t_baseline.sh: against an older build (the directory
# RTP_BASELINE_BIN, e.g. a build of the base commit: every stage comes from
# there, since builds of different protocol versions do not talk), the same
# launcher runs of one opaque surface give byte-identical frames (PNG and PFM, tolerance 0): one
# raycaster and 4 tiles (the framelets placed as they are), 4 and 8 bricks
# and the 2nd hit of 3 bricks (the merged FRAME), seen from the default
# view, from close by with the view panned, and from inside the volume.
# Without RTP_BASELINE_BIN it prints a SKIP.
set -u
. "$(dirname "$0")/../pipeline/lib.sh"
base=${RTP_BASELINE_BIN:-}
if [ -z "$base" ] || [ ! -x "$base/rtp-raycaster" ]; then
    skip "RTP_BASELINE_BIN (an older build's bin/ with rtp-raycaster) not given"
    exit 0
fi
if [ ! -x "$BIN/rtp-raycaster" ] || [ ! -x "$BIN/rtp-phantom" ] || [ ! -x "$BIN/rtp-loader" ]; then
    skip "rtp-raycaster, rtp-phantom and rtp-loader not all built"
    exit 0
fi
T=$TMPB/baseline.$$
mkdir -p "$T"
"$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/ph64.nrrd" >"$T/ph.log" 2>&1
ok $? "phantom head 64^3 written"
run() { # out bindir decomp n [snap args]
    local out=$1 bd=$2 dc=$3 n=$4
    shift 4
    RTP_BIN=$bd "$LAUNCHER" --run-dir "$T/run" --loader rtp-loader -r "$n" -t "$dc" \
        -s 64x64x64 -i "$T/ph64.nrrd" -w 128x128 -a --out "$T/$out" --frames 2 \
        --timeout-ms 60000 --deadline-ms 20000 "$@" >"$T/$out.log" 2>&1
}
views=("default:" "close:--eye 78,-4,46 --center 44,30,22" "inside:--eye 30,26,34 --center 46,42,28")
for v in "${views[@]}"; do
    name=${v%%:*}
    read -r -a args <<<"${v#*:}"
    for cfg in "screen 1" "screen 4" "object 4" "object 8" "object 3 --nth 2 --iso 1750"; do
        read -r -a c <<<"$cfg"
        tag="$name-${c[0]}${c[1]}${c[2]:+-nth}"
        run "old-$tag" "$base" "${c[@]}" "${args[@]}"
        s1=$?
        run "new-$tag" "$BIN" "${c[@]}" "${args[@]}"
        s2=$?
        same=1 n=0
        for f in "$T/old-$tag"/frame-*.p[nf][gm]; do
            n=$((n + 1))
            cmp -s "$f" "$T/new-$tag/$(basename "$f")" || same=0
        done
        [ $s1 -eq 0 ] && [ $s2 -eq 0 ] && [ $n -eq 4 ] && [ $same -eq 1 ]
        ok $? "$name view, ${c[*]}: frames byte-identical to the baseline ($n files, exits $s1 $s2)"
    done
done
check_clean "$T/run" "baseline runs"
[ -n "${KEEP:-}" ] || rm -rf "$T"
