#!/usr/bin/env bash
# tests/pipeline/pause.sh: a stage paused for 5 s (SIGSTOP, then SIGCONT)
# neither crashes nor wedges: the compositor, then a raycaster, stopped in
# the middle of an orbit; the orbit finishes and every frame after the
# pause is complete. The compositor paused for 30 s (issue 13: every stage
# survives a peer paused that long) with rtp-snap at its default flags.
# Stages started by hand (fake loader and raycaster, the real compositor;
# the real raycaster where built).
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/pause.$$
mkdir -p "$T"
stages_trap "$T"

# pause_case NAME WHO RC FRAMES SECONDS: an orbit at 64x64; WHO (comp or
# rc) is stopped for SECONDS once frame 10 is in; RC is fake or real. While a raycaster
# is stopped the orbit goes on with degraded frames, so it must be long
# enough to go on after the pause.
pause_case() {
    local name=$1 who=$2 kind=$3 nf=$4 len=$5 R=$T/$1 comp rc snap target i st n0
    shift 5 # the rest: rtp-snap flags of this case
    mkdir -p "$R/run"
    chmod 700 "$R/run"
    ep() { echo "ipc://$R/run/$1"; }
    if [ "$kind" = fake ]; then
        "$BIN/fake-loader" --bind "$(ep loader)" --ctl "$(ep ctl)" --sizes 64x64x64 &
    else
        "$BIN/rtp-loader" --session "pause$$" --bind "$(ep loader)" --ctl "$(ep ctl)" \
            "$T/head.nrrd" 2>"$R/loader.log" &
    fi
    pids+=($!)
    "$BIN/rtp-compositor" --framereq "$(ep pub)" --bind "$(ep framelet)" \
        --frame "$(ep frames)" --ctl "$(ep ctl)" 2>"$R/comp.log" &
    comp=$!
    pids+=($comp)
    if [ "$kind" = fake ]; then
        "$BIN/fake-raycaster" --rank 0 --framereq "$(ep pub)" --framelet "$(ep framelet)" \
            --ctl "$(ep ctl)" --delay-ms 100 2>"$R/rc.log" &
    else
        "$BIN/rtp-raycaster" --rank 0 --loader "$(ep loader)" --framereq "$(ep pub)" \
            --framelet "$(ep framelet)" --ctl "$(ep ctl)" 2>"$R/rc.log" &
    fi
    rc=$!
    pids+=($rc)
    "$BIN/rtp-snap" --pub "$(ep pub)" --frame-ep "$(ep frames)" --ctl "$(ep ctl)" \
        --loader "$(ep loader)" --size 64x64 --frames "$nf" --out "$R/out" --no-images \
        -v "$@" >"$R/snap.log" 2>&1 &
    snap=$!
    pids+=($snap)
    stages_wait_log "$R/snap.log" '^frame 10 ' 30 $snap
    target=$comp
    [ "$who" = rc ] && target=$rc
    kill -STOP $target
    sleep "$len"
    kill -CONT $target
    n0=$(grep -c '^frame' "$R/snap.log")
    wait $snap
    st=$?
    ok $st "$name: the orbit finished after the $len s pause (exit $st: $(tail -1 "$R/snap.log"))"
    kill -0 $comp 2>/dev/null && kill -0 $rc 2>/dev/null
    ok $? "$name: compositor and raycaster still running"
    # the frames in flight at SIGCONT may still be degraded: a resumed
    # SUB's expired ZMTP heartbeat drops and re-opens its subscription,
    # losing what was published meanwhile (4 frames seen); from the sixth
    # on, every frame is whole
    local after late
    after=$(grep '^frame' "$R/snap.log" | tail -n +$((n0 + 6)) | wc -l)
    late=$(grep '^frame' "$R/snap.log" | tail -n +$((n0 + 6)) | grep -c DEGRADED)
    [ "$(grep -c '^frame' "$R/snap.log")" -eq "$nf" ] && [ "$after" -ge 5 ] && [ "$late" -eq 0 ]
    ok $? "$name: $nf frames; $after from the sixth after SIGCONT on, $late of them degraded"
    ! grep -q -i 'assert\|abort' "$R/comp.log" "$R/rc.log"
    ok $? "$name: no assertion in the stages' logs"
    stages_stop
    stages_check_left "$name" "$R/run" "" "$R/run"
}

pause_case comp-fake comp fake 40 5 --timeout-ms 20000
pause_case rc-fake rc fake 150 5 --timeout-ms 20000
# rtp-snap's default flags: its wait for a frame (60 s without --timeout-ms)
# outlasts the pause
pause_case comp-30s comp fake 40 30
if [ -x "$BIN/rtp-raycaster" ] && [ -x "$BIN/rtp-loader" ] && [ -x "$BIN/rtp-phantom" ]; then
    "$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/head.nrrd" --quiet
    # a fixed 2 s deadline: the real raycaster's 8 ms frames would give an
    # adaptive deadline of about 30 ms, which a scheduling hiccup on a
    # loaded 2-core machine misses (1 degraded frame in 122 seen); 2 s is
    # still well inside the 5 s pause
    pause_case rc-real rc real 250 5 --timeout-ms 20000 --deadline-ms 2000
else
    skip "rc-real: rtp-raycaster, rtp-loader and rtp-phantom not all built"
fi
stages_check_left pause "$T/" "^rtpara-$(id -u)-pause$$\$"
exit $((tap_failed > 0))
