#!/usr/bin/env bash
# tests/pipeline/inflight.sh: frames in flight skip none. rtp-snap marks its
# FRAME_REQs RTP_FRAME_KEEP, so 2 real raycasters render every one of 2 (and
# 3) queued orbit frames: 0 degraded and the same PNG and PFM bytes as 1 in
# flight, screen and object space. The writer thread: a file it cannot
# write fails the run naming that file. Nothing left behind.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/inflight.$$
mkdir -p "$T"

run() { # name decomp in-flight [snap args]; the launcher's status
    local name=$1 dc=$2 k=$3
    shift 3
    "$LAUNCHER" --run-dir "$T/run-$name" --loader rtp-loader --raycaster osmesa \
        -r 2 -t "$dc" -i "$T/ph.nrrd" -w 128x128 \
        -a --out "$T/$name" --frames 12 --timeout-ms 60000 --deadline-ms 5000 --in-flight "$k" \
        "$@" >"$T/$name.log" 2>&1
}
ran() { # name decomp in-flight
    run "$@"
    ok $? "$1: launcher exits 0 ($(tail -1 "$T/$1.log"))"
    check_clean "$T/run-$1" "$1"
    grep -q '^rtp-snap: 12 frames .*, 0 degraded' "$T/$1.log"
    ok $? "$1: 12 frames, none degraded"
}
same() { # ref other: every frame's PNG and PFM byte-identical
    local a=$1 b=$2 f n=0 bad=""
    for f in "$T/$a"/frame-*.png "$T/$a"/frame-*.pfm; do
        n=$((n + 1))
        cmp -s "$f" "$T/$b/${f##*/}" || bad="$bad ${f##*/}"
    done
    [ "$n" -eq 24 ] && [ -z "$bad" ]
    ok $? "$b = $a: $n files byte-identical${bad:+ (differ:$bad)}"
}

if [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-phantom" ] && [ -x "$BIN/rtp-loader" ] &&
    "$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/ph.nrrd" >"$T/ph.log" 2>&1; then
    ran s1 screen 1
    ran s2 screen 2
    ran s3 screen 3
    same s1 s2
    same s1 s3
    # the plain bisection (--balance off): balanced bricks follow each run's
    # own measured costs, and a brick's depth rounds in its own texture
    # coordinates, so two runs would not compare byte for byte
    ran o1 object 1 --balance off
    ran o2 object 2 --balance off
    same o1 o2
    # The writer: frame 5's PNG cannot be renamed into place (a directory
    # holds its name); the run fails and says which file.
    mkdir -p "$T/werr/frame-0005.png"
    run werr screen 2
    st=$?
    [ $st -ne 0 ]; ok $? "write error: the launcher fails (status $st)"
    grep -q 'frame-0005.png' "$T/werr.log"
    ok $? "write error: named ($(grep -m1 'frame-0005' "$T/werr.log"))"
    [ -s "$T/werr/frame-0004.png" ] && [ ! -e "$T/werr/frame-0005.png.tmp" ]
    ok $? "write error: earlier frames written, no temporary file left"
    check_clean "$T/run-werr" "write error"
else
    skip "rtp-raycaster, rtp-loader or rtp-phantom not built"
fi
rm -rf "$T"
exit $((tap_failed > 0))
