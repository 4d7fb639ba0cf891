#!/usr/bin/env bash
# tests/pipeline/e2e.sh: end to end through scripts/rtpara — one raycaster,
# 3 tiles, 3 bricks and 4 bricks of a non-cubic volume give the same image
# and depth, also seen from close by with the view panned (bricks cut by the
# image border or outside it: footprint framelets) and from inside the volume; the n-th hit in object space equals the single-raycaster one;
# curvature-raw files; nothing left behind. Uses the real loader and
# raycaster where built (rtp-raycaster + rtp-phantom), the fake peers always.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/e2e.$$
mkdir -p "$T"
loader=$(test_loader)
make_volume "$T/v64.dat" 64 64 64
make_volume "$T/v644840.dat" 64 48 40

run() { # name raycaster volume sizes decomp nrc [snap args]
    local name=$1 rc=$2 vol=$3 sz=$4 dc=$5 n=$6
    shift 6
    "$LAUNCHER" --run-dir "$T/run-$name" --loader "$loader" --raycaster "$rc" \
        -r "$n" -t "$dc" -s "$sz" -i "$vol" -w 128x128 \
        -a --out "$T/$name" --frames 2 --timeout-ms 60000 --deadline-ms 20000 \
        "$@" >"$T/$name.log" 2>&1
    local st=$?
    ok $st "$name: launcher exits 0 ($(tail -1 "$T/$name.log"))"
    check_clean "$T/run-$name" "$name"
    [ -s "$T/$name/frame-0001.png" ] && [ -s "$T/$name/frame-0001.pfm" ] &&
        [ "$(wc -l <"$T/$name/stats.tsv")" -eq 3 ]
    ok $? "$name: 2 frames of PNG and PFM and stats.tsv written"
    grep -q ', 0 degraded' "$T/$name.log"
    ok $? "$name: no frame degraded"
}
same() { # ref other what [imgcmp args for colour]
    local a=$1 b=$2 what=$3 f out
    for f in 0000 0001; do
        out=$("$BIN/imgcmp" --tol 2 --frac 0.999 "$T/$a/frame-$f.png" "$T/$b/frame-$f.png")
        ok $? "$what: frame $f colour: $out"
        out=$("$BIN/imgcmp" --rel 1 --tol 1e-4 --frac 0.999 "$T/$a/frame-$f.pfm" "$T/$b/frame-$f.pfm")
        ok $? "$what: frame $f depth: $out"
    done
}

# --- the pipeline with fake raycasters (exact spheres) --------------------
fr=fake-raycaster
run f1 $fr "$T/v64.dat" 64x64x64 screen 1
run f3t $fr "$T/v64.dat" 64x64x64 screen 3
run f3b $fr "$T/v64.dat" 64x64x64 object 3
same f1 f3t "fake: 3 tiles = 1 raycaster"
same f1 f3b "fake: 3 bricks = 1 raycaster"
run f1n $fr "$T/v64.dat" 64x64x64 screen 1 --nth 2
run f3bn $fr "$T/v64.dat" 64x64x64 object 3 --nth 2
same f1n f3bn "fake: 2nd hit, 3 bricks = 1 raycaster"
"$BIN/imgcmp" --tol 2 --frac 0.99 "$T/f1/frame-0000.png" "$T/f1n/frame-0000.png" >/dev/null
[ $? -ne 0 ]; ok $? "fake: the 2nd hit image differs from the 1st (the test can fail)"
run fnc1 $fr "$T/v644840.dat" 64x48x40 screen 1
run fnc4 $fr "$T/v644840.dat" 64x48x40 object 4
same fnc1 fnc4 "fake: non-cubic 64x48x40, 4 bricks = 1 raycaster"
run fc1 $fr "$T/v64.dat" 64x64x64 screen 1 --shade curvature-raw
run fc3 $fr "$T/v64.dat" 64x64x64 object 3 --shade curvature-raw
head -c 2 "$T/fc3/frame-0000-curv.pfm" | grep -q PF
ok $? "fake: curvature-raw writes frame-0000-curv.pfm (PF, 3 channels)"
out=$("$BIN/imgcmp" --rel 1 --tol 1e-5 --frac 0.999 "$T/fc1/frame-0000-curv.pfm" "$T/fc3/frame-0000-curv.pfm")
ok $? "fake: curvature 3 bricks = 1 raycaster: $out"
# k1 = k2 = 1/r of the outer sphere (r = 0.8 * 32) at its pixels.
awk_out=$(od -A n -t f4 -v -j "$(head -3 "$T/fc1/frame-0000-curv.pfm" | wc -c)" \
    "$T/fc1/frame-0000-curv.pfm" | tr -s ' ' '\n' | grep -v -e '^$' -e inf | sort -u | head -3 | tr '\n' ' ')
case $awk_out in *0.0390625*) pass "fake: curvature values are 1/r of the spheres ($awk_out)" ;;
*) fail "fake: curvature values are 1/r of the spheres ($awk_out)" ;; esac

# --- the real raycaster on a phantom, where built ---------------------------
if [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-phantom" ] && [ -x "$BIN/rtp-loader" ]; then
    loader=rtp-loader
    if "$BIN/rtp-phantom" --help 2>&1 | grep -q -- --kind; then
        "$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/ph64.nrrd" >"$T/ph.log" 2>&1 ||
            "$BIN/rtp-phantom" --kind head --size 64x64x64 -o "$T/ph64.nrrd" >>"$T/ph.log" 2>&1
        "$BIN/rtp-phantom" --kind head --sizes 64x48x40 --out "$T/ph644840.nrrd" >>"$T/ph.log" 2>&1 ||
            "$BIN/rtp-phantom" --kind head --size 64x48x40 -o "$T/ph644840.nrrd" >>"$T/ph.log" 2>&1
    fi
    if [ -s "$T/ph64.nrrd" ] && [ -s "$T/ph644840.nrrd" ]; then
        rr=osmesa
        run r1 $rr "$T/ph64.nrrd" 64x64x64 screen 1
        run r3t $rr "$T/ph64.nrrd" 64x64x64 screen 3
        run r3b $rr "$T/ph64.nrrd" 64x64x64 object 3
        same r1 r3t "real: 3 tiles = 1 raycaster"
        same r1 r3b "real: 3 bricks = 1 raycaster"
        # skull iso: the 2nd crossing is the inside of the skull's far side
        run r1n $rr "$T/ph64.nrrd" 64x64x64 screen 1 --nth 2 --iso 1750
        run r3bn $rr "$T/ph64.nrrd" 64x64x64 object 3 --nth 2 --iso 1750
        same r1n r3bn "real: 2nd hit, 3 bricks = 1 raycaster"
        hits=$(od -A n -t f4 -v -j "$(head -3 "$T/r3bn/frame-0000.pfm" | wc -c)" "$T/r3bn/frame-0000.pfm" | tr -s ' ' '\n' | grep -c -v -e '^$' -e inf)
        [ "$hits" -gt 500 ]
        ok $? "real: the 2nd-hit image has hits ($hits pixels of 16384)"
        run rnc1 $rr "$T/ph644840.nrrd" 64x48x40 screen 1
        run rnc4 $rr "$T/ph644840.nrrd" 64x48x40 object 4
        same rnc1 rnc4 "real: non-cubic 64x48x40, 4 bricks = 1 raycaster"
        # footprints: close and panned (the image border cuts bricks, some
        # lie outside it), and the eye inside the volume (whole-image fallback)
        close=(--eye 78,-4,46 --center 44,30,22)
        run rc1 $rr "$T/ph64.nrrd" 64x64x64 screen 1 "${close[@]}"
        run rc4b $rr "$T/ph64.nrrd" 64x64x64 object 4 "${close[@]}"
        run rc8b $rr "$T/ph64.nrrd" 64x64x64 object 8 "${close[@]}"
        same rc1 rc4b "real: close and panned, 4 bricks = 1 raycaster"
        same rc1 rc8b "real: close and panned, 8 bricks = 1 raycaster"
        inside=(--eye 30,26,34 --center 46,42,28)
        run ri1 $rr "$T/ph64.nrrd" 64x64x64 screen 1 "${inside[@]}"
        run ri4b $rr "$T/ph64.nrrd" 64x64x64 object 4 "${inside[@]}"
        same ri1 ri4b "real: the eye inside the volume, 4 bricks = 1 raycaster"
    else
        fail "real: rtp-phantom did not write a head phantom ($(tail -2 "$T/ph.log" | tr '\n' ' '))"
    fi
else
    skip "real: rtp-raycaster, rtp-phantom and rtp-loader not all built"
fi
[ -n "${KEEP:-}" ] || rm -rf "$T"
