#!/usr/bin/env bash
# tests/pipeline/busy.sh: a raycaster busy for 1.5 s in one frame (its
# --test-delay-ms, standing in for a huge image or a brick's upload) stays
# in the table: its pulse thread's HEARTBEATs go on while the main thread
# works, so the driver takes no rank out and no frame is degraded. Without
# the thread both ranks were taken out ("no heartbeat for 1 s") and their
# work reassigned. Through the launcher, as a user starts it.
set -u
. "$(dirname "$0")/lib.sh"
T=$TMPB/busy.$$
mkdir -p "$T"
trap 'rm -rf "$T"' EXIT
if [ ! -x "$BIN/rtp-raycaster" ] || [ ! -x "$BIN/rtp-phantom" ]; then
    skip "rtp-raycaster or rtp-phantom not built"
    exit 0
fi
"$BIN/rtp-phantom" --kind head --sizes 64x64x32 --out "$T/head.nrrd" --quiet
ok $? "phantom written"
cat >"$T/slow-rc" <<EOS
#!/bin/sh
exec "$BIN/rtp-raycaster" --test-delay-ms 1500 "\$@"
EOS
chmod +x "$T/slow-rc"
timeout 90 "$LAUNCHER" -r 2 -i "$T/head.nrrd" -w 64x64 --raycaster "$T/slow-rc" \
    --viewer rtp-snap -a --out "$T/out" --frames 3 --deadline-ms 30000 >"$T/log" 2>&1
rc=$?
ok $rc "3 frames of 1.5 s each under the launcher (status $rc)"
summary=$(grep '^rtp-snap: 3 frames' "$T/log")
[[ $summary == *" 0 degraded"* ]]
ok $? "no frame degraded: ${summary#*: }"
[[ $summary == *" 0 reassignments"* ]]
ok $? "no rank taken out while busy"
! grep -q 'no heartbeat' "$T/log"
ok $? "no 'no heartbeat' line in the log"
[ "$rc" -eq 0 ] || sed 's/^/# /' "$T/log"
[ "$(ls "$T/out"/frame-*.png 2>/dev/null | wc -l)" -eq 3 ]
ok $? "3 PNGs written"
