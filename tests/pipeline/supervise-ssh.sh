#!/usr/bin/env bash
# tests/pipeline/supervise-ssh.sh: supervision in `rtpara --launch ssh`
# over two loopback "hosts" (sshd from tests/net/harness.sh): the stage
# SIGKILLed on its host ends its ssh, the launcher runs the same ssh
# command again after 0.5 s, the rank says HELLO again, the orbit completes
# with every frame, and no stage, session dir or segment is left behind.
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../net/harness.sh"
h_need_root "the ssh supervision test" || exit 0
h_need_cmd sshd openssh-server || exit 1
h_init supervise-ssh
BIN=${RTP_BIN:?run through make check}
uid=$(id -u)
h_snapshot_bin
check "launcher with ssh mode" h_launcher
h_e2e_volume
check "sshd on loopback" h_sshd_start
export RTP_SSH_OPTS="-F $H_SSH_CONFIG"
sessions() { ls -d /tmp/rtpara-"$uid"/ssh-* 2>/dev/null | sort; }
before=$(sessions)
N=1000
"$H_LAUNCHER" --launch ssh --hosts localhost,127.0.0.1 -r 2 -s 64x48x40 -i "$H_VOL" \
    -w 128x128 --ready-timeout 30000 -a --out "$H_DIR/o" --frames $N -v >"$H_DIR/run.log" 2>&1 &
lp=$!
H_PIDS+=("$lp")
h_wait 60 grep -q '^frame 15 ' "$H_DIR/run.log"
check "the orbit is running (frame 15)" grep -q '^frame 15 ' "$H_DIR/run.log"
# rank 1 runs on the second host (ranks go round the hosts)
vp=
for d in $(comm -13 <(echo "$before") <(sessions)); do
    [ -f "$d/raycaster_rank_1.pid" ] && vp=$(cat "$d/raycaster_rank_1.pid")
done
[ -n "$vp" ] && kill -KILL "$vp"
ok $? "raycaster rank 1 killed on its host (pid ${vp:-none})"
wait "$lp"; st=$?
n=$(ls "$H_DIR/o" | grep -c '^frame-[0-9]*\.png$')
[ $st -eq 0 ] && [ "$n" -eq $N ]; ok $? "the run exits 0 ($st) with all $N frame files ($n)"
grep -q -E "^rtpara: raycaster rank 1 on 127\.0\.0\.1 \(pid [0-9]+\) exited with status 137 \(SIGKILL\); restarting it in 0\.500 s \(restart 1\)$" "$H_DIR/run.log"
ok $? "a restart line: $(grep -m1 'restarting it' "$H_DIR/run.log")"
grep -q "^rtpara: restarts: raycaster rank 1 on 127.0.0.1: 1$" "$H_DIR/run.log"
ok $? "the summary: $(grep -m1 'restarts:' "$H_DIR/run.log")"
hellos=$(grep -c 'driver: HELLO from raycaster rank 1 pid' "$H_DIR/run.log")
[ "$hellos" -ge 2 ]; ok $? "rank 1 said HELLO again ($hellos HELLOs)"
last=$(tail -1 "$H_DIR/o/stats.tsv" | awk -F'\t' '{print $NF}')
[ "$last" = - ]; ok $? "the last frame is complete (missing '$last')"
check "no stage left on the hosts" h_wait 10 bash -c "! pgrep -f -- '[/]tmp/rtpara-$uid/ssh-' >/dev/null"
[ "$(sessions)" = "$before" ]; ok $? "the hosts' session dirs are removed"
[ "$(ls /dev/shm | grep -c "^rtpara-$uid-run-$lp-h")" -eq 0 ]; ok $? "no segment left"
