#!/usr/bin/env bash
# Recorded-message test BRICK_REQ -> BRICK: loader-mkrec writes a volume and
# the expected replies (computed independently); rtp-replay plays the
# requests into a live rtp-loader and checks every reply. A perturbed
# expectation must be refused.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
T=$RTP_TMP/loader-replay.$$; mkdir -p "$T"
B=$RTP_BIN
sess=rep$$
lpid=
cleanup() { [ -n "$lpid" ] && kill "$lpid" 2>/dev/null && wait "$lpid" 2>/dev/null; rm -rf "$T"; }
trap cleanup EXIT
# The loader binds before it has read the file and answers RTP_EBUSY until
# then: wait for its load line ("... in N ms"), not only for the socket.
wait_loaded() {
    for _ in $(seq 200); do grep -q '^rtp-loader: .* in .*ms' "$T/loader.err" 2>/dev/null && break; sleep 0.05; done
}

"$B/loader-mkrec" "$T/brick.rtprec" "$T/vol.raw" "$sess"
ok $? "loader-mkrec writes the volume and 3 request/reply pairs"
"$B/rtp-loader" --bind "ipc://$T/loader" --session "$sess" -q false "$T/vol.raw" 2>"$T/loader.err" &
lpid=$!
wait_loaded
timeout 30 "$B/rtp-replay" --play "$T/brick.rtprec" --check --timeout-ms 5000 \
    --socket "loader=req,connect,ipc://$T/loader" >"$T/check.out" 2>&1
rc=$?
[ $rc -eq 0 ] && [ "$(grep -c '^ok - entry' "$T/check.out")" -eq 3 ]
ok $? "rtp-replay --check: inline BRICK, shm BRICK and ERROR match the recording"
[ $rc -eq 0 ] || sed 's/^/# /' "$T/check.out"
# the same recording against a loader that quantizes: voxels must differ
kill "$lpid"; wait "$lpid"; lpid=
"$B/rtp-loader" --bind "ipc://$T/loader" --session "$sess" "$T/vol.raw" 2>"$T/loader.err" &
lpid=$!
wait_loaded
timeout 30 "$B/rtp-replay" --play "$T/brick.rtprec" --check --timeout-ms 5000 \
    --socket "loader=req,connect,ipc://$T/loader" >"$T/check2.out" 2>&1
rc=$?
[ $rc -eq 1 ] && grep -q '^not ok - entry' "$T/check2.out"
ok $? "rtp-replay --check refuses replies from a quantizing loader"
kill "$lpid"; wait "$lpid"; lpid=
[ ! -e "/dev/shm/rtpara-$(id -u)-$sess" ]
ok $? "no segment left"
