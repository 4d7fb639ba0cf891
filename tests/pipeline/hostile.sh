#!/usr/bin/env bash
# tests/pipeline/hostile.sh: peers that are not ours, and a framelet too big.
# With the stages started by hand (fake loader and raycaster, the real
# compositor and rtp-snap): 500 subscriptions from an XSUB at the viewer's
# PUB (aborted rtp-snap in libzmq 4.3.4 while the PUB sent heartbeats), a
# forged FRAME with id 2^63 at its frame PULL (hid every real frame), and
# 200 forged FRAMELETs for id 2^63 at the compositor (each stalled it 50 ms
# waiting for a FRAME_REQ): every run finishes and its frames equal a run
# without the intruder. Then a 512^2 curvature-raw framelet over
# --max-msg-mb 1: an ERROR naming the rank, the size and the limit, and a
# non-zero exit, not "DEGRADED" frames.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/hostile.$$
mkdir -p "$T"
stages_trap "$T"

# run NAME INTRUDER: a 16-frame orbit at 64x64 (300 ms a frame: the PUB
# must sit idle between FRAME_REQs for the flood to matter); INTRUDER is
# none, subflood, frame or framelet and starts once frame 3 is in.
run() {
    local name=$1 kind=$2 R=$T/$1
    mkdir -p "$R/run"
    chmod 700 "$R/run"
    ep() { echo "ipc://$R/run/$1"; }
    "$BIN/fake-loader" --bind "$(ep loader)" --ctl "$(ep ctl)" --sizes 64x64x64 &
    pids+=($!)
    "$BIN/rtp-compositor" --framereq "$(ep pub)" --bind "$(ep framelet)" \
        --frame "$(ep frames)" --ctl "$(ep ctl)" 2>"$R/comp.log" &
    pids+=($!)
    "$BIN/fake-raycaster" --rank 0 --framereq "$(ep pub)" --framelet "$(ep framelet)" \
        --ctl "$(ep ctl)" --delay-ms 300 &
    pids+=($!)
    "$BIN/rtp-snap" --pub "$(ep pub)" --frame-ep "$(ep frames)" --ctl "$(ep ctl)" \
        --loader "$(ep loader)" --size 64x64 --frames 16 --out "$R/out" \
        --timeout-ms 15000 -v >"$R/snap.log" 2>&1 &
    local snap=$!
    stages_wait_log "$R/snap.log" '^frame 3 ' 15 $snap
    case $kind in
    subflood) "$BIN/net-inject" --ep "$(ep pub)" --kind subflood --count 500 --ms 1500 ;;
    frame) "$BIN/net-inject" --ep "$(ep frames)" --kind frame --size 64x64 ;;
    framelet) "$BIN/net-inject" --ep "$(ep framelet)" --kind framelet --size 64x64 --count 200 \
        --ms 8000 ;;
    esac >"$R/inject.log" 2>&1
    wait $snap
    echo $? >"$R/status"
    stages_stop
}

same_frames() { # NAME: the 16 frames of NAME equal those of the run without intruder
    local f bad=0
    for f in $(seq -f %04g 0 15); do
        "$BIN/imgcmp" --tol 0 --frac 1 "$T/ref/out/frame-$f.png" "$T/$1/out/frame-$f.png" \
            >/dev/null 2>&1 || bad=$((bad + 1))
    done
    [ $bad -eq 0 ]
    ok $? "$1: all 16 frames equal the run without intruder ($bad differ)"
}

run ref none
st=$(cat "$T/ref/status")
[ "$st" -eq 0 ] && [ -s "$T/ref/out/frame-0015.png" ]
ok $? "reference run: 16 frames (exit $st)"

run flood subflood
st=$(cat "$T/flood/status")
grep -q '500 subscriptions queued' "$T/flood/inject.log"
ok $? "flood: $(cat "$T/flood/inject.log")"
[ "$st" -eq 0 ]
ok $? "flood: rtp-snap lived through 500 subscriptions and finished (exit $st: $(tail -1 "$T/flood/snap.log"))"
same_frames flood

run frame frame
st=$(cat "$T/frame/status")
[ "$st" -eq 0 ]
ok $? "forged FRAME 2^63: rtp-snap finished (exit $st: $(tail -1 "$T/frame/snap.log"))"
grep -q 'FRAME 9223372036854775808 on .* dropped: not requested' "$T/frame/snap.log"
ok $? "forged FRAME 2^63: dropped with a reason: $(grep -m1 'not requested' "$T/frame/snap.log")"
same_frames frame

run framelet framelet
st=$(cat "$T/framelet/status")
deg=$(grep -c DEGRADED "$T/framelet/snap.log")
[ "$st" -eq 0 ] && [ "$deg" -eq 0 ]
ok $? "200 forged FRAMELETs 2^63: rtp-snap finished, $deg degraded frames (exit $st)"
n=$(grep -c 'framelet of frame 9223372036854775808 .*never requested' "$T/framelet/comp.log")
[ "$n" -ge 1 ] && [ "$n" -le 3 ]
ok $? "forged FRAMELETs: dropped with a reason in $n rate-limited lines: $(grep -m1 'never requested' "$T/framelet/comp.log")"
same_frames framelet

# --- a framelet over the compositor's limit (the real raycaster) -----------
if [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-loader" ] && [ -x "$BIN/rtp-phantom" ]; then
    R=$T/big
    mkdir -p "$R/run"
    chmod 700 "$R/run"
    ep() { echo "ipc://$R/run/$1"; }
    "$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/head.nrrd" --quiet
    "$BIN/rtp-loader" --session "hostile$$" --bind "$(ep loader)" --ctl "$(ep ctl)" \
        "$T/head.nrrd" 2>"$R/loader.log" &
    pids+=($!)
    "$BIN/rtp-compositor" --max-msg-mb 1 --framereq "$(ep pub)" --bind "$(ep framelet)" \
        --frame "$(ep frames)" --ctl "$(ep ctl)" 2>"$R/comp.log" &
    pids+=($!)
    "$BIN/rtp-raycaster" --rank 0 --max-msg-mb 1 --loader "$(ep loader)" \
        --framereq "$(ep pub)" --framelet "$(ep framelet)" --ctl "$(ep ctl)" 2>"$R/rc.log" &
    pids+=($!)
    timeout 60 "$BIN/rtp-snap" --pub "$(ep pub)" --frame-ep "$(ep frames)" --ctl "$(ep ctl)" \
        --loader "$(ep loader)" -t object --shade curvature-raw --size 512x512 --frames 2 \
        --out "$R/out" --timeout-ms 20000 >"$R/snap.log" 2>&1
    st=$?
    stages_stop
    [ $st -ne 0 ] && [ $st -ne 124 ]
    ok $? "framelet over --max-msg-mb 1: rtp-snap fails (exit $st)"
    grep -q -E 'raycaster rank 0 reported.*framelet of frame 0 is [0-9.]+ MiB \([0-9]+x[0-9]+, .*over the limit 1 MiB \(--max-msg-mb\)' \
        "$R/snap.log"
    ok $? "the error names rank, size and limit: $(tail -1 "$R/snap.log")"
else
    skip "framelet over the limit: rtp-raycaster, rtp-loader and rtp-phantom not all built"
fi
stages_check_left hostile "$T/" "^rtpara-$(id -u)-hostile$$\$" "$T"
exit $((tap_failed > 0))
