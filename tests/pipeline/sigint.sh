#!/usr/bin/env bash
# tests/pipeline/sigint.sh: stopping the launcher, and its restart backoff.
# The launcher runs in the background of this script, so bash starts it
# with SIGINT ignored: SIGINT during normal running, while a raycaster is
# SIGSTOPped and while a restart backoff sleeps ends everything within a
# few seconds with status 130, the run directory and segment gone. A stage
# that stayed up 10 s before it died is restarted after 0.5 s again, one
# that died soon after its restart after the doubled backoff.
# rtp-raycaster on a 64^3 phantom, 128^2 frames.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/sigint.$$
mkdir -p "$T"
for p in rtp-raycaster rtp-loader rtp-compositor rtp-snap rtp-phantom; do
    [ -x "$BIN/$p" ] || { skip "sigint: $p not built"; exit 0; }
done
"$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/head.nrrd" --quiet ||
    { fail "rtp-phantom made no volume"; exit 1; }
lp=
trap '[ -n "$lp" ] && kill -KILL "$lp" 2>/dev/null; for p in $(procs_with "$T/"); do kill -CONT "$p"; kill -KILL "$p"; done 2>/dev/null' EXIT

start_run() { # name [launcher args]: the launcher in the background, pid in lp
    local name=$1; shift
    "$LAUNCHER" --run-dir "$T/run-$name" -r 2 -i "$T/head.nrrd" -s 64x64x64 -w 128x128 \
        --viewer rtp-snap --ready-timeout 20000 "$@" -a --out "$T/o-$name" --frames 100000 \
        --no-images -v >"$T/$name.log" 2>&1 &
    lp=$!
}
wait_log() { # name pattern timeout_s [count]
    local i
    for ((i = 0; i < $3 * 20; i++)); do
        [ "$(grep -c -E -- "$2" "$T/$1.log" 2>/dev/null)" -ge "${4:-1}" ] && return 0
        kill -0 "$lp" 2>/dev/null || break
        sleep 0.05
    done
    [ "$(grep -c -E -- "$2" "$T/$1.log")" -ge "${4:-1}" ]
}
stage_pid() { pgrep -f -- "$1 .*$T/run-$2/" | head -1; } # pattern name
# stop_int NAME: SIGINT to the launcher; it must be gone within 4 s, exit
# 130, and leave nothing
stop_int() {
    local name=$1 t0 t1 st i
    t0=$(date +%s%3N)
    kill -INT "$lp"
    for ((i = 0; i < 80; i++)); do kill -0 "$lp" 2>/dev/null || break; sleep 0.05; done
    t1=$(date +%s%3N)
    kill -0 "$lp" 2>/dev/null && { fail "$name: the launcher still runs 4 s after SIGINT"; kill -KILL "$lp"; }
    wait "$lp"; st=$?
    lp=
    [ $st -eq 130 ]; ok $? "$name: SIGINT ends the run in $((t1 - t0)) ms, exit 130 ($st)"
    grep -q '^rtpara: SIGINT: stopping the pipeline$' "$T/$name.log"
    ok $? "$name: the launcher says so: $(grep -m1 'SIGINT' "$T/$name.log")"
    ! grep -q 'ignored TERM; killing it' "$T/$name.log"
    ok $? "$name: every stage took its TERM (none needed a KILL)"
    check_clean "$T/run-$name" "$name" "$lp"
}

# ---- normal running ----------------------------------------------------------
start_run run
wait_log run '^frame 10 ' 60; ok $? "run: the orbit is running (frame 10)"
stop_int run

# ---- a raycaster SIGSTOPped ------------------------------------------------------
start_run stopped
wait_log stopped '^frame 10 ' 60; ok $? "stopped: the orbit is running (frame 10)"
vp=$(stage_pid "rtp-raycaster --rank 1" stopped)
[ -n "$vp" ] && kill -STOP "$vp"; ok $? "stopped: raycaster rank 1 SIGSTOPped (pid ${vp:-none})"
sleep 0.5
stop_int stopped

# ---- backoffs: doubled after a quick death, 0.5 s again after 10 s up ----------
start_run backoff
wait_log backoff '^frame 10 ' 60; ok $? "backoff: the orbit is running (frame 10)"
hello='HELLO from raycaster rank 1 pid'
for k in 1 2; do
    vp=$(stage_pid "rtp-raycaster --rank 1" backoff)
    [ -n "$vp" ] && kill -KILL "$vp"
    wait_log backoff "$hello" 20 $((k + 1))
    ok $? "backoff: rank 1 killed (pid ${vp:-none}) and back (HELLO $((k + 1)))"
done
sleep 10.5
vp=$(stage_pid "rtp-raycaster --rank 1" backoff)
[ -n "$vp" ] && kill -KILL "$vp"
wait_log backoff "$hello" 20 4
backoffs=$(grep -o 'raycaster rank 1 .*restarting it in [0-9.]* s' "$T/backoff.log" |
    sed 's/.*in \([0-9.]*\) s/\1/' | tr '\n' ' ')
[ "$backoffs" = "0.500 1.000 0.500 " ]
ok $? "backoff: 0.5 s, doubled to 1 s after a quick death, 0.5 s again after 10 s up ('$backoffs')"
stop_int backoff

# ---- SIGINT while a restart backoff sleeps -----------------------------------------
# rank 1's first start is the real raycaster; every later one exits 1 at once
cat >"$T/flaky-raycaster" <<EOF2
#!/bin/sh
f="$T/started-\$2"
[ -e "\$f" ] && exit 1
: >"\$f"
exec "$BIN/rtp-raycaster" "\$@"
EOF2
chmod +x "$T/flaky-raycaster"
start_run flaky --raycaster "$T/flaky-raycaster"
wait_log flaky '^frame 10 ' 60; ok $? "flaky: the orbit is running (frame 10)"
vp=$(stage_pid "rtp-raycaster --rank 1" flaky)
[ -n "$vp" ] && kill -KILL "$vp"
wait_log flaky 'raycaster rank 1 .*restarting it in 4.000 s' 20
ok $? "flaky: rank 1 in its 4 s backoff: $(grep 'restarting it in' "$T/flaky.log" | tail -1)"
sleep 0.3
stop_int flaky
grep -q -E '^rtpara: restarts: raycaster rank 1: 3$' "$T/flaky.log"
ok $? "flaky: no restart after the SIGINT (3 before it): $(grep -m1 'restarts:' "$T/flaky.log")"
[ -n "${KEEP:-}" ] || rm -rf "$T"
exit $((tap_failed > 0))
