#!/usr/bin/env bash
# tests/pipeline/surfaces.sh: several translucent surfaces end to end
# through scripts/rtpara (docs/CONVENTIONS.md, "Several surfaces"): skin at
# opacity 0.3 over the skull of the head phantom with rtp-snap's --iso,
# --opacity and --color lists; 1 raycaster, 3 tiles and 3 bricks give the
# same picture; the translucent skin differs from the opaque one;
# stats.tsv's header comment holds the flags; bad entries are refused
# naming the flag, the entry and the value.
set -u
. "$(dirname "$0")/lib.sh"
if [ ! -x "$BIN/rtp-raycaster" ] || [ ! -x "$BIN/rtp-phantom" ] || [ ! -x "$BIN/rtp-loader" ]; then
    skip "rtp-raycaster, rtp-phantom and rtp-loader not all built"
    exit 0
fi
T=$TMPB/surfaces.$$
mkdir -p "$T"
"$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/ph.nrrd" >"$T/ph.log" 2>&1
ok $? "phantom head 64^3 written"
surf=(--iso 550,1750 --opacity 0.3,1 --color d1806e,e6ccb2)
run() { # name decomp n [snap args]
    local name=$1 dc=$2 n=$3
    shift 3
    "$LAUNCHER" --run-dir "$T/run-$name" --loader rtp-loader -r "$n" -t "$dc" -s 64x64x64 \
        -i "$T/ph.nrrd" -w 128x128 -a --out "$T/$name" --frames 2 --timeout-ms 60000 \
        --deadline-ms 20000 "$@" >"$T/$name.log" 2>&1
    local st=$?
    ok $st "$name: launcher exits 0 ($(tail -1 "$T/$name.log"))"
    check_clean "$T/run-$name" "$name"
}
run s1 screen 1 "${surf[@]}"
run s3 screen 3 "${surf[@]}"
run o3 object 3 "${surf[@]}"
run skin screen 1 --iso 550
head -1 "$T/s1/stats.tsv" | grep -qx '# surfaces: --iso 550,1750 --opacity 0.3,1 --color d1806e,e6ccb2'
ok $? "stats.tsv's header comment: $(head -1 "$T/s1/stats.tsv")"
sed -n 2p "$T/s1/stats.tsv" | grep -q '^frame	total_ms'
ok $? "stats.tsv: the column header follows the comment"
head -1 "$T/skin/stats.tsv" | grep -q '^frame	'
ok $? "one default surface: stats.tsv starts with the column header, as before"
for f in 0000 0001; do
    out=$("$BIN/imgcmp" --tol 2 --frac 0.999 "$T/s1/frame-$f.png" "$T/s3/frame-$f.png")
    ok $? "frame $f: 3 tiles = 1 raycaster: $out"
    out=$("$BIN/imgcmp" --tol 2 --frac 0.999 "$T/s1/frame-$f.png" "$T/o3/frame-$f.png")
    ok $? "frame $f: 3 bricks = 1 raycaster (colour): $out"
    out=$("$BIN/imgcmp" --rel 1 --tol 1e-4 --frac 0.999 "$T/s1/frame-$f.pfm" "$T/o3/frame-$f.pfm")
    ok $? "frame $f: 3 bricks = 1 raycaster (depth): $out"
done
"$BIN/imgcmp" --tol 2 --frac 0.9 "$T/s1/frame-0000.png" "$T/skin/frame-0000.png" >/dev/null
[ $? -ne 0 ]
ok $? "the translucent skin over the skull differs from the opaque skin (the test can fail)"
bad() { # what expected-text snap args
    local what=$1 want=$2
    shift 2
    "$LAUNCHER" --run-dir "$T/run-bad" --loader rtp-loader -r 1 -s 64x64x64 -i "$T/ph.nrrd" \
        -w 64x64 -a --out "$T/bad" --frames 1 --timeout-ms 30000 "$@" >"$T/bad.log" 2>&1
    local st=$?
    [ $st -ne 0 ] && grep -qF -- "$want" "$T/bad.log"
    ok $? "$what: refused (exit $st): $(grep -m1 -F -- "$want" "$T/bad.log")"
    check_clean "$T/run-bad" "$what"
}
bad "--opacity 1,1.5" "--opacity '1,1.5': entry 2 '1.5' not in [0, 1]" --iso 550,1750 --opacity 1,1.5
bad "--color with a bad entry" "--color 'd1806e,zz': entry 2 'zz' is not a colour" \
    --iso 550,1750 --color d1806e,zz
bad "more opacities than surfaces" "--opacity has 3 entries but there are 2 surfaces" \
    --iso 550,1750 --opacity 1,1,1
[ -n "${KEEP:-}" ] || rm -rf "$T"
