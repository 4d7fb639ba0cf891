#!/usr/bin/env bash
# tests/pipeline/dicom.sh: a DICOM series (uncompressed, and JPEG lossless)
# renders through scripts/rtpara the same picture and depth as the NRRD of
# the same phantom (rtp-snap, the real raycaster); a folder of two series
# runs with --series; nothing left behind.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/pipe-dicom.$$
mkdir -p "$T"
trap 'rm -rf "$T"' EXIT
if ! { [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-phantom" ] && [ -x "$BIN/rtp-loader" ]; }; then
    skip "rtp-raycaster, rtp-phantom and rtp-loader not all built"
    exit 0
fi
ph() { "$BIN/rtp-phantom" --kind head --sizes 64x48x40 --type i16 --spacing 1,1.2,1.5 --quiet "$@"; }
ph --out "$T/v.nrrd" && ph --out "$T/s/" && ph --out "$T/j/" --dicom-syntax jpeg-lossless
ok $? "rtp-phantom wrote the NRRD and two DICOM series of one phantom"
# The plain bisection (--balance off): two runs compare to the last bit, and
# balanced bricks would follow each run's own measured costs.
run() { # name volume [launcher args]
    local name=$1 vol=$2
    shift 2
    "$LAUNCHER" --run-dir "$T/run-$name" --loader rtp-loader -r 2 -t object -s 64x48x40 \
        -i "$vol" -w 128x128 "$@" -a --out "$T/$name" --frames 2 --iso 550 \
        --timeout-ms 60000 --deadline-ms 20000 --balance off >"$T/$name.log" 2>&1
    ok $? "$name: launcher exits 0 ($(tail -1 "$T/$name.log"))"
    check_clean "$T/run-$name" "$name"
}
same() { # ref other what
    local f out
    for f in 0000 0001; do
        out=$("$BIN/imgcmp" --tol 0 --frac 1 "$T/$1/frame-$f.png" "$T/$2/frame-$f.png")
        ok $? "$3: frame $f colour: $out"
        out=$("$BIN/imgcmp" --rel 1 --tol 1e-6 --frac 1 "$T/$1/frame-$f.pfm" "$T/$2/frame-$f.pfm")
        ok $? "$3: frame $f depth: $out"
    done
}
run nrrd "$T/v.nrrd"
run dcm "$T/s"
run jpg "$T/j"
same nrrd dcm "DICOM series = NRRD"
same nrrd jpg "JPEG-lossless DICOM series = NRRD"
cp "$T"/j/* "$T/s/"
uid=$("$BIN/rtp-loader" --info "$T/j" | sed -n 's/^series: //p')
run two "$T/s" --series "$uid"
same nrrd two "two series in the folder, --series picks one: = NRRD"
exit $((tap_failed > 0))
