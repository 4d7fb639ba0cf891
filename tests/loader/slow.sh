#!/usr/bin/env bash
# tests/loader/slow.sh: a loader that takes 7 s to load (the test-only
# --test-delay-ms), started by scripts/rtpara: raycasters wait for it as
# long as it says "loading" (they gave up after a fixed 5 s, blaming the
# endpoint) and the run renders; with --ready-timeout 3000 the driver ends
# the start naming the loader as still loading. Nothing is left behind.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
ROOT=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
T=$RTP_TMP/loader-slow.$$; mkdir -p "$T"
trap 'rm -rf "$T"' EXIT
uid=$(id -u)

# the loader, 7 s slower: the launcher's --loader takes a program
cat >"$T/slow-loader" <<EOF
#!/bin/sh
exec "$RTP_BIN/rtp-loader" --test-delay-ms \${SLOW_MS:-7000} "\$@"
EOF
chmod +x "$T/slow-loader"
printf '\x20\x00\x20\x00\x20\x00\x08' >"$T/v.dat"
head -c $((32 * 32 * 32)) /dev/urandom >>"$T/v.dat"

# run NAME [launcher args...]: the launcher in $T/NAME, its pid in lpid
run() {
    local name=$1; shift
    mkdir -p "$T/$name"
    (cd "$T/$name" && exec "$ROOT/scripts/rtpara" -r 2 -i "$T/v.dat" -s 32x32x32 -w 64x64 \
        --loader "$T/slow-loader" --viewer rtp-snap "$@" -a --frames 3 --out ./o \
        >"$T/$name/out.log" 2>&1) &
    lpid=$!
    timeout 60 tail --pid="$lpid" -f /dev/null
    wait "$lpid"
}
left() { # pid: what the run with launcher pid left behind
    local segs procs
    segs=$(ls /dev/shm | grep -c "^rtpara-$uid-run-$1$")
    procs=$(pgrep -f -- "$T/" | grep -vx "$$" || true)
    [ "$segs" -eq 0 ] && [ -z "$procs" ] && [ ! -e "/tmp/rtpara-$uid/run-$1" ] &&
        { [ -z "${XDG_RUNTIME_DIR:-}" ] || [ ! -e "$XDG_RUNTIME_DIR/rtpara/run-$1" ]; }
}

t0=$(date +%s%N)
run ok; rc=$?
ms=$((($(date +%s%N) - t0) / 1000000))
sed 's/^/# /' "$T/ok/out.log" | head -20
n=$(ls "$T/ok/o"/frame-*.png 2>/dev/null | wc -l)
[ $rc -eq 0 ] && [ "$n" -eq 3 ]
ok $? "7 s loader under the launcher: exit $rc, $n of 3 frames written in $ms ms"
[ $ms -ge 7000 ]; ok $? "... the run did wait for the load ($ms ms >= 7000)"
w=$(grep -c "raycaster [01]: loader .*: loading .*v.dat: .*%; waiting" "$T/ok/out.log")
r=$(grep -Ec "raycaster [01]: loader .*: ready after ([6-9]|[1-9][0-9])\.[0-9] s" "$T/ok/out.log")
[ "$w" -eq 2 ] && [ "$r" -eq 2 ]
ok $? "... both raycasters said the loader is loading ($w) and waited for it ($r)"
! grep -q "no reply to VOLUME_INFO_REQ" "$T/ok/out.log"; ok $? "... no VOLUME_INFO timeout"
left "$lpid"; ok $? "... nothing left (processes, run directory, segment)"

run short --ready-timeout 3000; rc=$?
sed 's/^/# /' "$T/short/out.log" | head -8
[ $rc -ne 0 ] && grep -q "stages not ready after 3000 ms: loader (loading .*v.dat: test delay" \
    "$T/short/out.log"
ok $? "--ready-timeout 3000 with the 7 s loader: the start fails naming the loader as loading"
left "$lpid"; ok $? "... nothing left"
exit $((tap_failed > 0))
