#!/usr/bin/env bash
# tests/pipeline/occ.sh: occlusion culling end to end (raycaster/README.md,
# "Occlusion"): the head phantom in 4 and 8 bricks through scripts/rtpara
# gives the same bytes (PNG and depth) with culling on, off
# (RTP_RC_NO_OCC=1) and against a loader that refuses OCC_REQ
# (RTP_LOADER_NO_OCC=1, as one from before it: the raycasters say so and
# render every ray), a sub-region (--region) and u16 voxels (-q false)
# included; the raycasters report culled rays (RTP_RC_OCC_COUNT), so the
# test fails if culling never engages; and the bricks match one raycaster.
# The bricks stay the plain bisection (--balance off): balanced bricks follow
# each run's own measured costs, and a brick's depth rounds in its own
# texture coordinates, so two runs would not compare byte for byte;
# tests/pipeline/balance.sh renders balanced bricks, culling on.
set -u
. "$(dirname "$0")/lib.sh"
if [ ! -x "$BIN/rtp-raycaster" ] || [ ! -x "$BIN/rtp-phantom" ] || [ ! -x "$BIN/rtp-loader" ]; then
    skip "rtp-raycaster, rtp-phantom and rtp-loader not all built"
    exit 0
fi
T=$TMPB/occ.$$
mkdir -p "$T"
"$BIN/rtp-phantom" --kind head --sizes 96x96x64 --out "$T/ph.nrrd" >"$T/ph.log" 2>&1
ok $? "phantom head 96x96x64 written"
run() { # name decomp n [launcher args]
    local name=$1 dc=$2 n=$3
    shift 3
    RTP_RC_VERBOSE=1 RTP_RC_OCC_COUNT=1 "$LAUNCHER" --run-dir "$T/run-$name" --loader rtp-loader -r "$n" -t "$dc" \
        -i "$T/ph.nrrd" -w 128x128 -a --out "$T/$name" --frames 3 --timeout-ms 60000 \
        --deadline-ms 20000 -v --balance off "$@" >"$T/$name.log" 2>&1
    ok $? "$name: launcher exits 0 ($(grep -c '^frame ' "$T/$name.log") frames)"
    check_clean "$T/run-$name" "$name"
}
same() { # a b what
    local f out st=0
    for f in 0000 0001 0002; do
        cmp -s "$T/$1/frame-$f.png" "$T/$2/frame-$f.png" &&
            cmp -s "$T/$1/frame-$f.pfm" "$T/$2/frame-$f.pfm" || st=1
    done
    ok $st "$3: frames 0-2 the same bytes (PNG and depth)"
}
culled() { # log: the largest culled-ray count any raycaster reported
    sed -n 's/.* \([0-9]*\) of [0-9]* rays culled$/\1/p' "$1" | sort -n | tail -1
}
run o4 object 4
RTP_RC_NO_OCC=1 run o4off object 4
same o4 o4off "4 bricks, culling on = off"
n=$(culled "$T/o4.log")
[ "${n:-0}" -gt 0 ]
ok $? "4 bricks: a raycaster culled rays (${n:-none} in its busiest frame)"
! grep -q "rays culled" "$T/o4off.log"
ok $? "RTP_RC_NO_OCC=1: no occluder pass"
RTP_LOADER_NO_OCC=1 run o4old object 4
same o4 o4old "4 bricks, a loader without OCC_GRID"
grep -q "no occlusion culling: loader .*OCC_REQ refused" "$T/o4old.log"
ok $? "a loader without OCC_GRID: the raycasters say so ($(grep -m1 -o 'no occlusion culling.*' "$T/o4old.log" | cut -c1-90))"
run o8 object 8
RTP_RC_NO_OCC=1 run o8off object 8
same o8 o8off "8 bricks, culling on = off"
run r4 object 4 --region 10,8,6,76,80,50
RTP_RC_NO_OCC=1 run r4off object 4 --region 10,8,6,76,80,50
same r4 r4off "4 bricks of a region, culling on = off"
run q4 object 4 -q false
RTP_RC_NO_OCC=1 run q4off object 4 -q false
same q4 q4off "4 bricks of u16 voxels (-q false), culling on = off"
n=$(culled "$T/q4.log")
[ "${n:-0}" -gt 0 ]
ok $? "u16: a raycaster culled rays (${n:-none})"
run s1 screen 1
for f in 0000 0002; do
    out=$("$BIN/imgcmp" --tol 2 --frac 0.999 "$T/s1/frame-$f.png" "$T/o4/frame-$f.png")
    ok $? "frame $f: 4 bricks with culling = 1 raycaster (colour): $out"
    out=$("$BIN/imgcmp" --rel 1 --tol 1e-4 --frac 0.999 "$T/s1/frame-$f.pfm" "$T/o4/frame-$f.pfm")
    ok $? "frame $f: 4 bricks with culling = 1 raycaster (depth): $out"
done
[ -n "${KEEP:-}" ] || rm -rf "$T"
