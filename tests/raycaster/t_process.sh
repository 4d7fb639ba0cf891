#!/usr/bin/env bash
# tests/raycaster/t_process.sh: both executables (rtp-raycaster on OSMesa,
# rtp-raycaster-egl on EGL_PLATFORM=surfaceless; and bricks inline with
# --no-shm) as processes behind a real rtp-loader: a recorded FRAME_REQ -> FRAMELET case (expectations from the
# reference renderer) replayed with rtp-replay --check (colour within 2,
# depth within 1e-5 relative, curvature within 2e-2, at most 0.5% of the
# pixels beyond); SIGTERM gives exit 0; a dead loader, a bad flag and an
# unknown device give clear errors and non-zero exits, never a hang.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
BIN=${RTP_BIN:-$(cd "$(dirname "$0")/../.." && pwd)/bin}
T=${RTP_TMP:-/tmp}/rc-proc.$$
mkdir -p "$T/run" && chmod 700 "$T/run"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
    [ -n "${KEEP:-}" ] || rm -rf "$T"
}
trap cleanup EXIT
ep() { echo "ipc://$T/run/$1"; }

"$BIN/rc-mkcase" "$T/sphere.dat" "$T/case.rtprec"
ok $? "rc-mkcase wrote the volume and the recorded case"
"$BIN/rtp-loader" -q false --session "rct$$" --bind "$(ep loader)" \
    "$T/sphere.dat" 2>"$T/loader.log" &
loader=$!
pids+=("$loader")

for run in rtp-raycaster rtp-raycaster-egl rtp-raycaster:--no-shm; do
    exe=${run%%:*}
    extra=${run#"$exe"}
    extra=${extra#:}
    for i in $(seq 50); do [ -S "$T/run/loader" ] && break; sleep 0.1; done
    EGL_PLATFORM=surfaceless "$BIN/$exe" --rank 0 --loader "$(ep loader)" \
        --framereq "$(ep pub)" --framelet "$(ep framelet)" --ctl "$(ep ctl)" \
        $extra 2>"$T/$exe.log" &
    rc=$!
    pids+=("$rc")
    timeout 60 "$BIN/rtp-replay" --play "$T/case.rtprec" --check \
        --tolerance color=2,depth=1e-5,curv=2e-2,frac=0.005 --timeout-ms 20000 \
        --socket framereq=pub,bind,"$(ep pub)" \
        --socket framelet=pull,bind,"$(ep framelet)" \
        --socket ctl=pull,bind,"$(ep ctl)" \
        --await-hello 1 --hello-channel ctl >"$T/replay-$exe.log" 2>&1
    st=$?
    sed 's/^/# /' "$T/replay-$exe.log" | head -12
    n=$(grep -c '^ok' "$T/replay-$exe.log")
    [ $st -eq 0 ] && [ "$n" -ge 5 ]
    ok $? "$exe $extra: recorded FRAME_REQs replay to the reference framelets (exit $st, $n ok)"
    kill -TERM "$rc"
    t0=$SECONDS
    wait "$rc"
    st=$?
    [ $st -eq 0 ] && [ $((SECONDS - t0)) -le 3 ]
    ok $? "$exe $extra: SIGTERM -> exit 0 (status $st)"
    pids=("$loader")
    grep -q "error\|Error" "$T/$exe.log" && sed 's/^/# /' "$T/$exe.log" | head -5
done

# the SUB connects before the ctl: a first "viewer" only publishes
# heartbeats (its ctl is elsewhere), so the raycaster's HELLO finds no
# connection; the real one binds both later and must still get the HELLO
EGL_PLATFORM=surfaceless "$BIN/rtp-raycaster" --rank 0 --loader "$(ep loader)" \
    --framereq "$(ep pub4)" --framelet "$(ep framelet4)" --ctl "$(ep ctl4)" 2>"$T/late.log" &
rc=$!
pids+=("$rc")
timeout 20 "$BIN/rtp-replay" --play "$T/case.rtprec" --timeout-ms 1500 \
    --socket framereq=pub,bind,"$(ep pub4)" --socket ctl=pull,bind,"$(ep elsewhere)" \
    --await-hello 1 --hello-channel ctl >"$T/early.log" 2>&1
timeout 60 "$BIN/rtp-replay" --play "$T/case.rtprec" --check \
    --tolerance color=2,depth=1e-5,curv=2e-2,frac=0.005 --timeout-ms 20000 \
    --socket framereq=pub,bind,"$(ep pub4)" --socket framelet=pull,bind,"$(ep framelet4)" \
    --socket ctl=pull,bind,"$(ep ctl4)" --await-hello 1 --hello-channel ctl >"$T/late-replay.log" 2>&1
st=$?
ok $st "HELLO retried: a viewer whose ctl binds after the SUB had heartbeats still gets it (exit $st: $(grep -v '^ok' "$T/late-replay.log" | tail -1))"
kill -TERM "$rc"
wait "$rc"
pids=("$loader")

# a dead loader: a clear error naming the loader, no hang
t0=$SECONDS
timeout 20 "$BIN/rtp-raycaster" --rank 3 --loader "$(ep nobody)" --loader-timeout 400 \
    --framereq "$(ep pub2)" --framelet "$(ep fl2)" --ctl "$(ep ctl2)" 2>"$T/dead.log"
st=$?
[ $st -ne 0 ] && [ $st -ne 124 ] && grep -q "loader.*nobody.*no reply" "$T/dead.log"
ok $? "no loader: exit $st after $((SECONDS - t0)) s: $(head -1 "$T/dead.log")"

"$BIN/rtp-raycaster" --rank x --loader a --framereq b --framelet c --ctl d 2>"$T/flag.log"
st=$?
[ $st -eq 2 ] && grep -q -- "--rank.*'x'" "$T/flag.log"
ok $? "bad --rank: exit $st: $(head -1 "$T/flag.log")"
"$BIN/rtp-raycaster" --rank 0 --loader a 2>"$T/flag2.log"
st=$?
[ $st -eq 2 ] && grep -q -- "missing --framereq" "$T/flag2.log"
ok $? "missing flag: exit $st: $(head -1 "$T/flag2.log")"

out=$("$BIN/rtp-raycaster-egl" --list-devices 2>&1)
st=$?
[ $st -eq 0 ] && echo "$out" | grep -q surfaceless
ok $? "rtp-raycaster-egl --list-devices: $(echo "$out" | tr '\n' ';')"
EGL_PLATFORM=device timeout 20 "$BIN/rtp-raycaster-egl" --gpu 99 --rank 0 \
    --loader "$(ep loader)" --framereq "$(ep p3)" --framelet "$(ep f3)" \
    --ctl "$(ep c3)" 2>"$T/gpu.log"
st=$?
[ $st -ne 0 ] && [ $st -ne 124 ] && grep -q "gpu 99" "$T/gpu.log"
ok $? "--gpu 99: exit $st: $(head -1 "$T/gpu.log")"

kill -TERM "$loader"; wait "$loader"
pids=()
left=$(ls /dev/shm 2>/dev/null | grep -c "rct$$")
[ "$left" -eq 0 ]
ok $? "no shared-memory segment left behind"
