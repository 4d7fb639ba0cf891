#!/usr/bin/env bash
# tests/pipeline/supervise.sh: the launcher's supervision with its default
# settings — SIGKILL of a raycaster, the compositor or the loader mid-orbit:
# the stage is restarted after 0.5 s, says HELLO again, the orbit completes
# with every frame written, the restart is counted, nothing is left behind;
# a stage that dies 5 times in 60 s is given up with a message while the
# rest keeps running. rtp-raycaster on a 64^3 phantom, 128^2 frames.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/supervise.$$
mkdir -p "$T"
uid=$(id -u)
for p in rtp-raycaster rtp-loader rtp-compositor rtp-snap rtp-phantom; do
    [ -x "$BIN/$p" ] || { skip "supervision: $p not built"; exit 0; }
done
"$BIN/rtp-phantom" --kind head --sizes 64x64x64 --out "$T/head.nrrd" --quiet ||
    { fail "rtp-phantom made no volume"; exit 1; }
N=200

# start_run NAME [launcher args] [-a snap args]: the launcher in the
# background, its pid in lp, its log in $T/NAME.log
start_run() {
    local name=$1; shift
    "$LAUNCHER" --run-dir "$T/run-$name" -r 2 -i "$T/head.nrrd" -s 64x64x64 -w 128x128 \
        --viewer rtp-snap --ready-timeout "${ready:-20000}" "$@" >"$T/$name.log" 2>&1 &
    lp=$!
}
wait_log() { # name pattern timeout_s
    local i
    for ((i = 0; i < $3 * 20; i++)); do
        grep -q -E -- "$2" "$T/$1.log" 2>/dev/null && return 0
        kill -0 "$lp" 2>/dev/null || break
        sleep 0.05
    done
    grep -q -E -- "$2" "$T/$1.log"
}
stage_pid() { pgrep -f -- "$1 .*$T/run-$2/" | head -1; } # pattern name
frames_written() { ls "$T/o-$1" 2>/dev/null | grep -c '^frame-[0-9]*\.png$'; }

# kill_case NAME PATTERN LABEL ROLE RANK: SIGKILL the stage matching
# PATTERN (its launcher name LABEL, its HELLO "ROLE rank RANK") at frame 15
kill_case() {
    local name=$1 pat=$2 label=$3 role=$4 rank=$5 vp st n hellos nf=${frames:-$N}
    start_run "$name" -a --out "$T/o-$name" --frames "$nf" -v
    wait_log "$name" '^frame 15 ' 60
    ok $? "$name: the orbit is running (frame 15)" || return
    vp=$(stage_pid "$pat" "$name")
    [ -n "$vp" ]; ok $? "$name: found the $label (pid ${vp:-none})" || return
    kill -KILL "$vp"
    [ "$name" = loader ] && loader_extra
    wait "$lp"; st=$?
    n=$(frames_written "$name")
    [ $st -eq 0 ] && [ "$n" -eq "$nf" ]
    ok $? "$name: the run exits 0 ($st) with all $nf frame files ($n)"
    grep -q -F "rtpara: $label (pid $vp) exited with status 137 (SIGKILL); restarting it in 0.500 s (restart 1)" "$T/$name.log"
    ok $? "$name: a restart line names the stage, status and backoff: $(grep -m1 "restarting it" "$T/$name.log")"
    grep -q -E "^rtpara: restarts: (.*, )?$label: 1(,|$)" "$T/$name.log"
    ok $? "$name: the summary counts the restart: $(grep -m1 'restarts:' "$T/$name.log")"
    hellos=$(grep -c "driver: HELLO from $role rank $rank pid" "$T/$name.log")
    [ "$hellos" -ge 2 ]; ok $? "$name: the restarted $label said HELLO again ($hellos HELLOs)"
    check_clean "$T/run-$name" "$name" "$lp"
}

# The loader case goes on: once the new loader said HELLO (its segment made
# again over the dead one's), raycaster rank 0 is killed too, so its restart
# must read VOLUME_INFO and bricks from the new loader; the last frames are
# complete again.
loader_extra() {
    local i
    for ((i = 0; i < 200; i++)); do
        [ "$(grep -c 'HELLO from loader rank 0' "$T/loader.log")" -ge 2 ] && break
        sleep 0.05
    done
    [ "$(grep -c 'HELLO from loader rank 0' "$T/loader.log")" -ge 2 ]
    ok $? "loader: the restarted loader said HELLO"
    grep -q "reaped stale segment /rtpara-$uid-run-$lp " "$T/loader.log"
    ok $? "loader: it reaped the dead loader's segment: $(grep -m1 'reaped' "$T/loader.log")"
    [ -e "/dev/shm/rtpara-$uid-run-$lp" ]; ok $? "loader: and made it again"
    local rp
    rp=$(stage_pid "rtp-raycaster --rank 0" loader)
    [ -n "$rp" ] && kill -KILL "$rp"
    ok $? "loader: raycaster rank 0 killed after the loader's restart (pid ${rp:-none})"
    wait_log loader 'raycaster rank 0 \(pid [0-9]+\) exited .*restarting it' 10
    ok $? "loader: the launcher restarts rank 0 while the orbit runs"
}

kill_case raycaster "rtp-raycaster --rank 1" "raycaster rank 1" raycaster 1
last=$(tail -1 "$T/o-raycaster/stats.tsv" | awk -F'\t' '{print $NF}')
[ "$last" = - ]; ok $? "raycaster: the last frame is complete (missing '$last')"
# (10 s: how long rtp-snap waits for a frame; the FRAME_REQ lost with the
# compositor comes back well before, re-published by the driver)
ready=10000 kill_case compositor "rtp-compositor" compositor compositor 0
# (more frames: the orbit must outlast rank 0's restart after the loader's)
frames=$((3 * N)) kill_case loader "rtp-loader" loader loader 0
grep -q -E "^rtpara: restarts: .*raycaster rank 0: 1" "$T/loader.log"
ok $? "loader: raycaster rank 0 restarted after it: $(grep -m1 'restarts:' "$T/loader.log")"
last=$(tail -1 "$T/o-loader/stats.tsv" | awk -F'\t' '{print $NF}')
[ "$last" = - ]; ok $? "loader: the last frame is complete (missing '$last')"

# --- a stage that dies 5 times in 60 s is given up; the rest goes on ---------
# rank 1's first start is the real raycaster; every later one exits 1 at once
cat >"$T/flaky-raycaster" <<EOF
#!/bin/sh
f="$T/started-\$2"
[ -e "\$f" ] && { echo "flaky-raycaster: rank \$2 refuses to start again" >&2; exit 1; }
: >"\$f"
exec "$BIN/rtp-raycaster" "\$@"
EOF
chmod +x "$T/flaky-raycaster"
start_run flaky --raycaster "$T/flaky-raycaster" -a --out "$T/o-flaky" --frames 100000 -v
wait_log flaky '^frame 15 ' 60
ok $? "flaky: the orbit is running (frame 15)"
vp=$(stage_pid "rtp-raycaster --rank 1" flaky)
[ -n "$vp" ] && kill -KILL "$vp"
ok $? "flaky: raycaster rank 1 killed (pid ${vp:-none})"
t0=$(date +%s%3N)
wait_log flaky 'raycaster rank 1 .*5th death in 60 s; not restarting it again' 40
ok $? "flaky: given up with a message: $(grep -m1 'not restarting it again' "$T/flaky.log")"
t1=$(date +%s%3N)
backoffs=$(grep -o 'raycaster rank 1 .*restarting it in [0-9.]* s' "$T/flaky.log" |
    sed 's/.*in \([0-9.]*\) s/\1/' | tr '\n' ' ')
[ "$backoffs" = "0.500 1.000 2.000 4.000 " ]
ok $? "flaky: backoffs 0.5, 1, 2, 4 s before giving up ('$backoffs', $((t1 - t0)) ms)"
n0=$(grep -c '^frame ' "$T/flaky.log")
sleep 1.5
n1=$(grep -c '^frame ' "$T/flaky.log")
kill -0 "$lp" 2>/dev/null && [ "$n1" -gt "$n0" ]
ok $? "flaky: the rest keeps running: $((n1 - n0)) frames in the 1.5 s after giving up"
[ -n "$(stage_pid "rtp-compositor" flaky)" ] && [ -n "$(stage_pid "rtp-raycaster --rank 0" flaky)" ]
ok $? "flaky: compositor and rank 0 still up"
kill -TERM "$lp"
wait "$lp"; st=$?
[ $st -eq 143 ]; ok $? "flaky: SIGTERM ends the run (exit $st)"
grep -q "^rtpara: given up (died 5 times in 60 s): raycaster rank 1$" "$T/flaky.log"
ok $? "flaky: the summary names it: $(grep -m1 'given up' "$T/flaky.log")"
grep -q "^rtpara: restarts: raycaster rank 1: 4$" "$T/flaky.log"
ok $? "flaky: 4 restarts counted: $(grep -m1 'restarts:' "$T/flaky.log")"
check_clean "$T/run-flaky" flaky "$lp"
[ -n "${KEEP:-}" ] || rm -rf "$T"
