#!/usr/bin/env bash
# tests/pipeline/replay.sh: recorded framelets -> exactly the recorded frame.
# mkcomprec writes FRAME_REQs and FRAMELETs (screen tiles, bricks with n-th
# hit lists, curvature, a truncated framelet, late framelets, a missing rank)
# and the FRAMEs expected (computed by brute force); rtp-replay plays them
# into a running rtp-compositor and checks every FRAME exactly.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/replay.$$
mkdir -p "$T/run"
chmod 700 "$T/run"
ep() { echo "ipc://$T/run/$1"; }
"$BIN/mkcomprec" "$T/comp.rtprec"
ok $? "mkcomprec wrote the recording"
"$BIN/rtp-compositor" --framereq "$(ep pub)" --bind "$(ep framelet)" --frame "$(ep frame)" \
    --ctl "$(ep ctl)" -v 2>"$T/comp.log" &
comp=$!
trap 'kill -TERM $comp 2>/dev/null; wait $comp 2>/dev/null' EXIT
"$BIN/rtp-replay" --play "$T/comp.rtprec" --check \
    --tolerance color=0,depth=0,curv=0,frac=1 --timeout-ms 5000 \
    --socket framereq=pub,bind,"$(ep pub)" --socket framelet=push,connect,"$(ep framelet)" \
    --socket frame=pull,bind,"$(ep frame)" --socket ctl=pull,bind,"$(ep ctl)" \
    --await-hello 1 --hello-channel ctl >"$T/replay.log" 2>&1
st=$?
sed 's/^/# /' "$T/replay.log" | head -20
n=$(grep -c '^ok' "$T/replay.log")
[ $st -eq 0 ] && [ "$n" -ge 7 ]
ok $? "rtp-replay: all 7 recorded frames exact (exit $st, $n ok lines)"
kill -TERM $comp; wait $comp; st=$?
trap - EXIT
ok $st "rtp-compositor exits 0 on SIGTERM"
grep -q "bad message on .*framelet.* dropped" "$T/comp.log"
ok $? "the truncated framelet was reported and dropped: $(grep -m1 'bad message' "$T/comp.log")"
grep -q "7 frames, 2 degraded, 2 late" "$T/comp.log"
ok $? "compositor counted 7 frames, 2 degraded, 2 late framelets: $(tail -1 "$T/comp.log")"
[ ! -e "$T/run/framelet" ]; ok $? "the compositor removed its bound socket file"
[ -n "${KEEP:-}" ] || rm -rf "$T"
