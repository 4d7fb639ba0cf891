#!/usr/bin/env bash
# rtp-record and rtp-replay over real ZeroMQ sockets: a recording played
# into a recorder comes back intact; --check accepts it and refuses a
# perturbed expectation, accepts an object-space framelet cut tighter to
# its hits and refuses one cut past them; bad usage and a truncated file
# get clear errors.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
T=$RTP_TMP/recrep.$$; mkdir -p "$T"
B=$RTP_BIN
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; rm -rf "$T"; }
trap cleanup EXIT

"$B/proto-mkrec" "$T/in.rtprec"; ok $? "write a recording of 3 framelets"
"$B/proto-mkrec" "$T/bad.rtprec" --perturb

timeout 20 "$B/rtp-record" --out "$T/got.rtprec" --count 3 \
    --socket "framelet=pull,bind,ipc://$T/fl" 2>"$T/rec.err" & pids+=($!)
rpid=$!
sleep 0.3
timeout 20 "$B/rtp-replay" --play "$T/in.rtprec" --socket "framelet=push,connect,ipc://$T/fl"
ok $? "replay the stimuli into the recorder"
wait "$rpid"; ok $? "recorder exits after --count messages"
[ ! -e "$T/fl" ]; ok $? "the recorder removed the ipc socket file it bound"
n=$("$B/rtp-replay" --list "$T/got.rtprec" | grep -c $'\tout\tframelet\tFRAMELET')
[ "$n" -eq 3 ]; ok $? "recording holds 3 framelets as expectations (got $n)"

# --check: a replay acting as the endpoint under test pushes the stimuli;
# the checker pulls and compares with the expectations.
replay_check() { # EXPECT: in.rtprec pushed into `rtp-replay --check EXPECT`; its status
    local expect=$1
    timeout 20 "$B/rtp-replay" --play "$expect" --check --timeout-ms 3000 \
        --socket "framelet=pull,bind,ipc://$T/chk" >"$T/check.out" 2>&1 & local cpid=$!
    sleep 0.3
    timeout 20 "$B/rtp-replay" --play "$T/in.rtprec" --socket "framelet=push,connect,ipc://$T/chk"
    wait "$cpid"
}
replay_check "$T/got.rtprec"; rc=$?
[ $rc -eq 0 ] && [ "$(grep -c '^ok - entry' "$T/check.out")" -eq 3 ]
ok $? "--check accepts the matching replies"

# Expectations with perturbed pixels: turn the perturbed stimuli into
# expectations by recording them.
timeout 20 "$B/rtp-record" --out "$T/badexp.rtprec" --count 3 \
    --socket "framelet=pull,bind,ipc://$T/fl2" 2>/dev/null & rpid=$!
sleep 0.3
timeout 20 "$B/rtp-replay" --play "$T/bad.rtprec" --socket "framelet=push,connect,ipc://$T/fl2"
wait "$rpid"
replay_check "$T/badexp.rtprec"; rc=$?
[ $rc -eq 1 ] && grep -q '^not ok - entry 2: FRAMELET on framelet: FRAMELET: 128 of 128 pixels differ' "$T/check.out"
ok $? "--check refuses a perturbed frame and says which pixels ($(grep -c '^not ok' "$T/check.out") mismatch)"
# With a colour tolerance of 50 the perturbation passes.
timeout 20 "$B/rtp-replay" --play "$T/badexp.rtprec" --check --tolerance color=15 --timeout-ms 3000 \
    --socket "framelet=pull,bind,ipc://$T/chk" >"$T/check.out" 2>&1 & cpid=$!
sleep 0.3
timeout 20 "$B/rtp-replay" --play "$T/in.rtprec" --socket "framelet=push,connect,ipc://$T/chk"
wait "$cpid"; ok $? "--tolerance color=15 accepts it"

# Object space: a FRAMELET may carry any rectangle that holds its hits
# (docs/PROTOCOL.md), so --check compares two object-space rectangles over
# their union, pixels outside one without a hit; screen space's must match.
for m in full tight cut screen; do "$B/proto-mkrec" "$T/o$m.rtprec" --rect $m; done
timeout 20 "$B/rtp-record" --out "$T/oexp.rtprec" --count 3 \
    --socket "framelet=pull,bind,ipc://$T/fl3" 2>/dev/null & rpid=$!
sleep 0.3
timeout 20 "$B/rtp-replay" --play "$T/ofull.rtprec" --socket "framelet=push,connect,ipc://$T/fl3"
wait "$rpid"
rect_check() { # EXPECT STIMULI: STIMULI pushed into `rtp-replay --check EXPECT`; its status
    timeout 20 "$B/rtp-replay" --play "$1" --check --timeout-ms 3000 \
        --socket "framelet=pull,bind,ipc://$T/chk" >"$T/check.out" 2>&1 & local cpid=$!
    sleep 0.3
    timeout 20 "$B/rtp-replay" --play "$2" --socket "framelet=push,connect,ipc://$T/chk"
    wait "$cpid"
}
rect_check "$T/oexp.rtprec" "$T/otight.rtprec"
ok $? "--check accepts an object-space framelet cut to its hits (columns 4-15 of 16)"
rect_check "$T/oexp.rtprec" "$T/ocut.rtprec"; rc=$?
[ $rc -eq 1 ] && grep -q '^not ok - entry 1: FRAMELET on framelet: FRAMELET: 8 of 128 pixels differ' "$T/check.out"
ok $? "--check refuses one cut past its hits: $(grep -m1 '^not ok' "$T/check.out")"
rect_check "$T/got.rtprec" "$T/oscreen.rtprec"; rc=$?
[ $rc -eq 1 ] && grep -q '^not ok - entry 1: FRAMELET on framelet: FRAMELET: field geometry differs' "$T/check.out"
ok $? "--check refuses a screen-space framelet of another rectangle: $(grep -m1 '^not ok' "$T/check.out")"

# Nothing arrives: a timeout, not a hang.
timeout 20 "$B/rtp-replay" --play "$T/got.rtprec" --check --timeout-ms 300 \
    --socket "framelet=pull,bind,ipc://$T/none" >"$T/to.out" 2>&1
rc=$?
[ $rc -eq 1 ] && grep -q 'no FRAMELET on framelet within 300 ms' "$T/to.out"
ok $? "missing reply times out with a clear message"

"$B/rtp-replay" --play "$T/in.rtprec" --socket "framelet=shove,bind,ipc://$T/x" 2>"$T/err"
rc=$?; [ $rc -eq 2 ] && grep -q "type 'shove' is not pub" "$T/err"; ok $? "bad socket type is named"
"$B/rtp-replay" --play "$T/in.rtprec" --tolerance colour=2 --socket "f=push,bind,ipc://$T/x" 2>"$T/err"
rc=$?; [ $rc -eq 2 ] && grep -q "key 'colour'" "$T/err"; ok $? "bad tolerance key is named"
size=$(stat -c %s "$T/in.rtprec")
head -c $((size - 7)) "$T/in.rtprec" >"$T/trunc.rtprec"
"$B/rtp-replay" --list "$T/trunc.rtprec" >/dev/null 2>"$T/err"
rc=$?; [ $rc -eq 1 ] && grep -q "trunc.rtprec: entry 3: message of" "$T/err"; ok $? "truncated recording: $(cat "$T/err")"
ls "$T"/*.tmp >/dev/null 2>&1; [ $? -ne 0 ]; ok $? "no half-written .tmp files left"
