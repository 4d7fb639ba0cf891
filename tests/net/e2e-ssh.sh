#!/usr/bin/env bash
# tests/net/e2e-ssh.sh: `rtpara --launch ssh` with 4 raycasters over two
# hosts — loopback sshd (localhost,127.0.0.1) and two network namespaces
# with their own sshd — gives the same image and depth as local mode, in
# screen and object decomposition, with per-session CURVE keys on the hosts,
# and leaves no process, session dir or shared-memory segment behind.
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/harness.sh"
h_need_root "the ssh end-to-end test" || exit 0
h_need_cmd sshd openssh-server || exit 1
h_init e2e-ssh
BIN=${RTP_BIN:?run through make check}
uid=$(id -u)
h_snapshot_bin
check "launcher with ssh and slurm modes" h_launcher
h_e2e_volume
vol=$H_VOL

# sessions dirs made on the hosts (all hosts share this filesystem here)
sessions() { ls -d /tmp/rtpara-"$uid"/ssh-* 2>/dev/null | sort; }
segments() { ls /dev/shm 2>/dev/null | grep -c "^rtpara-$uid-run-.*-h[0-9]*$"; }

h_e2e_run local-screen screen --run-dir "$H_DIR/run-local-s"
h_e2e_run local-object object --run-dir "$H_DIR/run-local-o"

# --- loopback sshd: two "hosts" on this machine -----------------------------
check "sshd on loopback" h_sshd_start
export RTP_SSH_OPTS="-F $H_SSH_CONFIG"
before=$(sessions); segs0=$(segments)
# watch the hosts' session dirs while the first run goes: keys 0700/0600
(
    for _ in $(seq 200); do
        for d in /tmp/rtpara-"$uid"/ssh-*; do
            [ -f "$d/keys/server.key" ] && [ -f "$d/loader.pid" ] || continue
            stat -c '%a %n' "$d/keys" "$d/keys/server.key" "$d/keys/client-1.key" >"$H_DIR/modes.txt"
            tr '\0' '\n' <"/proc/$(cat "$d/loader.pid")/environ" 2>/dev/null |
                grep '^RTP_CURVE' >"$H_DIR/env.txt"
            exit 0
        done
        sleep 0.05
    done
) &
watcher=$!
h_e2e_run ssh-screen screen --launch ssh --hosts localhost,127.0.0.1
wait $watcher
h_e2e_run ssh-object object --launch ssh --hosts localhost,127.0.0.1
h_e2e_same local-screen ssh-screen "ssh, 2 hosts, 4 tiles = local"
h_e2e_same local-object ssh-object "ssh, 2 hosts, 4 bricks = local"
modes=$(awk '{print $1}' "$H_DIR/modes.txt" 2>/dev/null | tr '\n' ' ')
check "session keys on the host: dir 0700, secret keys 0600 ($modes)" test "$modes" = "700 600 600 "
check "loader on the host ran with the session's CURVE dir and its own client key ($(tr '\n' ' ' <"$H_DIR/env.txt" 2>/dev/null))" \
    bash -c "grep -q '^RTP_CURVE_DIR=/tmp/rtpara-$uid/ssh-.*/keys\$' '$H_DIR/env.txt' && grep -q '^RTP_CURVE_CLIENT=[0-9]' '$H_DIR/env.txt'"
check "session dirs removed from the hosts" test "$(sessions)" = "$before"
check "no shared-memory segment left on the hosts" test "$(segments)" -eq "$segs0"
left=$(pgrep -af -- "/tmp/rtpara-$uid/ssh-" | grep -v pgrep)
check "no stage left running on the hosts${left:+: $left}" test -z "$left"

# --- intruders while frames render: a wrong key, no key, forged content ---
timeout 120 "$H_LAUNCHER" --run-dir "$H_DIR/run-local-l" -r 4 -t object -s 64x48x40 -i "$vol" \
    -w 128x128 -a --out "$H_DIR/o-local-long" --frames 60 --timeout-ms 30000 --deadline-ms 20000 \
    >"$H_DIR/local-long.log" 2>&1
check "local reference run of 60 frames ($(grep -v -e pyenv -e '^rm: ' "$H_DIR/local-long.log" | tail -1))" \
    test -s "$H_DIR/o-local-long/frame-0059.png"
# what the compositor's host logs for each intruder (extended regexps)
wrong_key_re="CURVE: refused peer .* with client key"
no_key_re="CURVE: refused a peer on .*(no CURVE key|without a CURVE key)"
forged_re="rtp-compositor: bad message .* dropped: .*length"
# intruders_logged LOG: the compositor's host refused both intruders without
# a listed key, and its decoder dropped the forged framelets
intruders_logged() {
    grep -Eq "$wrong_key_re" "$1" && grep -Eq "$no_key_re" "$1" && grep -Eq "$forged_re" "$1"
}
# The intruded run's viewer starts its frames only once all three intruders
# are logged, so that they meet a running pipeline however fast the frames
# come; they go on injecting while the frames render.
gate=$H_DIR/rtp-snap-gated
{
    echo '#!/usr/bin/env bash'
    declare -p wrong_key_re no_key_re forged_re
    declare -f intruders_logged
    echo "for _ in \$(seq 600); do intruders_logged '$H_DIR/ssh-intr.log' && break; sleep 0.1; done"
    echo "exec '$BIN/rtp-snap' \"\$@\""
} >"$gate"
chmod +x "$gate"
intr() { # waits for the compositor's endpoint, then runs the 3 intruders
    local ep= i
    for i in $(seq 300); do
        ep=$(grep "starting compositor" "$H_DIR/ssh-intr.log" 2>/dev/null |
            grep -o "'--bind' 'tcp://[0-9.]*:[0-9]*'" | grep -o 'tcp://[0-9.]*:[0-9]*')
        [ -n "$ep" ] && [ -f "$H_DIR/run-intr/keys/server.pub" ] && break
        sleep 0.05
    done
    [ -n "$ep" ] || { echo "no compositor endpoint" >"$H_DIR/intr.err"; return 1; }
    "$BIN/rtp-keygen" --dir "$H_DIR/intruder-keys" --peers 1
    cp "$H_DIR/run-intr/keys/server.pub" "$H_DIR/intruder-keys/server.pub"
    local run="--ms 120000 --until $H_DIR/intr.stop"
    RTP_CURVE_DIR=$H_DIR/intruder-keys RTP_CURVE_CLIENT=0 "$BIN/net-inject" --ep "$ep" --kind good $run >"$H_DIR/intr-wrong.log" 2>&1 &
    "$BIN/net-inject" --ep "$ep" --kind good --no-key $run >"$H_DIR/intr-nokey.log" 2>&1 &
    RTP_CURVE_DIR=$H_DIR/run-intr/keys RTP_CURVE_CLIENT=0 "$BIN/net-inject" --ep "$ep" --kind forged $run >"$H_DIR/intr-forged.log" 2>&1 &
    wait
}
# The intruders inject until the intruded run has ended, not for a fixed
# time: on a busy machine the compositor may bind seconds after the
# launcher says it starts it.
intr &
intr_pid=$!
timeout 120 "$H_LAUNCHER" -v --launch ssh --hosts localhost,127.0.0.1 --run-dir "$H_DIR/run-intr" \
    --viewer "$gate" \
    -r 4 -t object -s 64x48x40 -i "$vol" -w 128x128 -a --out "$H_DIR/o-ssh-intr" --frames 60 \
    --timeout-ms 30000 --deadline-ms 20000 >"$H_DIR/ssh-intr.log" 2>&1
st=$?
touch "$H_DIR/intr.stop"
wait $intr_pid
check "intruded run: launcher exits 0 ($st), no frame degraded ($(grep -e '^rtp-snap:' -e '^rtpara: viewer' "$H_DIR/ssh-intr.log" | tail -1))" \
    bash -c "[ $st -eq 0 ] && grep -q ', 0 degraded' '$H_DIR/ssh-intr.log'"
check "the intruders ran ($(cat "$H_DIR"/intr-*.log 2>/dev/null | tr '\n' ' '))" \
    bash -c "grep -q queued '$H_DIR/intr-wrong.log' && grep -q queued '$H_DIR/intr-nokey.log' && grep -q queued '$H_DIR/intr-forged.log'"
bad=0
for f in $(seq -f %04g 0 59); do
    "$BIN/imgcmp" --tol 2 --frac 0.999 "$H_DIR/o-local-long/frame-$f.png" "$H_DIR/o-ssh-intr/frame-$f.png" >/dev/null 2>&1 || bad=$((bad + 1))
done
check "all 60 frames equal the local ones despite the intruders ($bad differ)" test $bad -eq 0
check "wrong-key intruder refused and logged by the compositor's host" \
    grep -Eq "$wrong_key_re" "$H_DIR/ssh-intr.log"
check "intruder without a key refused and logged" \
    grep -Eq "$no_key_re" "$H_DIR/ssh-intr.log"
check "forged framelets from a listed key dropped by the decoder with a reason" \
    grep -Eq "$forged_re" "$H_DIR/ssh-intr.log"

# --- the launcher SIGKILLed mid-run: the hosts clean up by themselves ------
"$H_LAUNCHER" --launch ssh --hosts localhost,127.0.0.1 -r 4 -t screen -s 64x48x40 \
    -i "$vol" -w 128x128 -a --no-files --frames 100000 -v --timeout-ms 30000 >"$H_DIR/kill.log" 2>&1 &
lp=$!
H_PIDS+=("$lp")
h_wait 60 grep -q '^frame 3 ' "$H_DIR/kill.log"
check "SIGKILL: pipeline running before the signal" grep -q '^frame 3 ' "$H_DIR/kill.log"
kill -KILL $lp
wait $lp 2>/dev/null
check "SIGKILL: the hosts' stages stop within 10 s" \
    h_wait 10 bash -c "! pgrep -f -- '[/]tmp/rtpara-$uid/ssh-' >/dev/null"
check "SIGKILL: the hosts' session dirs are removed" h_wait 10 bash -c "[ \"\$(ls -d /tmp/rtpara-$uid/ssh-* 2>/dev/null | sort)\" = '$before' ]"
check "SIGKILL: no segment left" h_wait 10 bash -c "[ \$(ls /dev/shm | grep -c '^rtpara-$uid-run-$lp-h') -eq 0 ]"

# a host that cannot be reached: a clear error, nothing started
out=$(timeout 60 "$H_LAUNCHER" --launch ssh --hosts localhost,nosuchhost.invalid -r 2 --run-dir "$H_DIR/run-bad" \
    -i "$vol" -s 64x48x40 -w 64x64 -a --no-files 2>&1); st=$?
check "unresolvable host refused naming it (exit $st): $(echo "$out" | tail -1)" \
    bash -c "[ $st -ne 0 ] && grep -q 'nosuchhost.invalid' <<<\"\$1\"" _ "$out"
check "and leaves no session dir" test "$(sessions)" = "$before"
check "and its run dir is removed" test ! -e "$H_DIR/run-bad"
out=$(timeout 60 "$H_LAUNCHER" --launch ssh -r 2 -i "$vol" -s 64x48x40 -a --no-files 2>&1); st=$?
check "--launch ssh without --hosts refused: $out" \
    bash -c "[ $st -ne 0 ] && grep -q 'needs --hosts' <<<\"\$1\"" _ "$out"

# --- two network namespaces as separate hosts --------------------------------
if h_netns_switch && h_netns_host 1 && a1=$H_NS_ADDR && n1=$H_NS &&
    h_sshd_start "$n1" "$a1" && h_netns_host 2 && a2=$H_NS_ADDR && n2=$H_NS &&
    h_sshd_start "$n2" "$a2"; then
    pass "two namespace hosts $a1 and $a2 with sshd"
    h_e2e_run ns-screen screen --launch ssh --hosts "$a1,$a2"
    h_e2e_run ns-object object --launch ssh --hosts "$a1,$a2"
    h_e2e_same local-screen ns-screen "ssh, 2 namespace hosts, 4 tiles = local"
    h_e2e_same local-object ns-object "ssh, 2 namespace hosts, 4 bricks = local"
    RTP_REMOTE_LOADERS=first h_e2e_run ns-inline object --launch ssh --hosts "$a1,$a2" -v
    h_e2e_same local-object ns-inline "ssh, loader on host 1 only, host 2 gets inline bricks over tcp: 4 bricks = local"
    check "host 2's raycasters asked host 1's loader with --no-shm" \
        bash -c "grep 'starting raycaster rank 1 on $a2' '$H_DIR/ns-inline.log' | grep -q \"'--loader' 'tcp://$a1:[0-9]*' '--no-shm'\""
    check "and only one loader ran" test "$(grep -c 'starting loader on' "$H_DIR/ns-inline.log")" -eq 1
    check "session dirs removed after the namespace runs" test "$(sessions)" = "$before"
else
    fail "two namespace hosts with sshd"
fi
h_e2e_finish
