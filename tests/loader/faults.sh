#!/usr/bin/env bash
# tests/loader/faults.sh: rtp-loader when memory or its input fails under it
# (issue 13) — a /dev/shm smaller than the served volume (a private mount
# namespace with a 16 MiB tmpfs, as root) is a clear error naming the size
# needed, the space there and the ways out, with no segment left (it died of
# SIGBUS, leaving its segment); a file truncated while it loads (the
# test-only --test-delay-ms holds the load) is an error naming the file, the
# segment removed, and a raycaster waiting for the loader reports that
# reason instead of a timeout.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
# shellcheck source=tests/lib/stages.sh
. "$(dirname "$0")/../lib/stages.sh"
T=$RTP_TMP/loader-faults.$$; mkdir -p "$T"
L=$RTP_BIN/rtp-loader
stages_trap "$T"
uid=$(id -u)

# ---- /dev/shm too small ------------------------------------------------
# 20 MiB of served voxels from a 20 KiB file: gzip'd zeros
nrrd_gz() { # path type sizes
    { printf 'NRRD0004\ntype: %s\ndimension: 3\nsizes: %s\nendian: little\nencoding: gzip\n\n' "$2" "$3"
      head -c $((20 << 20)) /dev/zero | gzip -1; } >"$1"
}
nrrd_gz "$T/u8.nrrd" uchar "256 256 320"
nrrd_gz "$T/u16.nrrd" ushort "128 256 320"
if [ "$uid" -ne 0 ]; then
    skip "small /dev/shm: needs root for a private mount namespace (unshare -m)"
elif ! unshare -m true 2>/dev/null; then
    skip "small /dev/shm: unshare -m is not permitted here"
else
    # in a private mount namespace: 16 MiB tmpfs on /dev/shm, the loader, and
    # what is left there afterwards
    cat >"$T/small.sh" <<EOF
mount -t tmpfs -o size=16m tmpfs /dev/shm || exit 99
"$L" --session sm$$ --bind "ipc://$T/l-sm" "\$@"
echo "rc=\$?"
echo "left=\$(ls /dev/shm | wc -l)"
EOF
    out=$(timeout -k 1 20 unshare -m bash "$T/small.sh" "$T/u8.nrrd" 2>&1)
    echo "$out" | sed 's/^/# /'
    grep -q "^rc=1$" <<<"$out" &&
        grep -q "shared memory /rtpara-$uid-sm$$ needs 20 MiB but /dev/shm has 16 MiB free" <<<"$out" &&
        grep -q "make /dev/shm larger" <<<"$out"
    ok $? "16 MiB /dev/shm, 20 MiB to serve: exit 1 naming the size needed, the space and the way out"
    grep -q "^left=0$" <<<"$out"; ok $? "... no segment left in /dev/shm"
    ! grep -qi "bus error" <<<"$out"; ok $? "... no SIGBUS"
    out=$(timeout -k 1 20 unshare -m bash "$T/small.sh" -q false "$T/u16.nrrd" 2>&1)
    grep -q "^rc=1$" <<<"$out" && grep -q "needs 20 MiB" <<<"$out" &&
        grep -q "or -q true serves 8 bits in 10 MiB" <<<"$out" && grep -q "^left=0$" <<<"$out"
    ok $? "-q false of u16: the error offers -q true (10 MiB), no segment left"
fi

# ---- the input truncated while it loads --------------------------------
printf '\x40\x00\x40\x00\x40\x00\x10' >"$T/v16.dat"
head -c $((64 * 64 * 64 * 2)) /dev/urandom >>"$T/v16.dat"
sess=tr$$
seg=/dev/shm/rtpara-$uid-$sess
mkdir -m 700 "$T/run"
ep() { echo "ipc://$T/run/$1"; }
"$L" -q false --session "$sess" --bind "$(ep loader)" --test-delay-ms 1500 "$T/v16.dat" \
    2>"$T/trunc.log" &
lp=$!
pids+=("$lp")
for _ in $(seq 100); do [ -e "$seg" ] && break; sleep 0.05; done
[ -e "$seg" ]; ok $? "the loading loader holds its segment"
# a raycaster that waits for it meanwhile
"$RTP_BIN/rtp-raycaster" --rank 0 --loader "$(ep loader)" --framereq "$(ep pub)" \
    --framelet "$(ep fl)" --ctl "$(ep ctl)" 2>"$T/rc.log" &
rp=$!
pids+=("$rp")
sleep 0.5
truncate -s 4096 "$T/v16.dat"
timeout 10 tail --pid="$lp" -f /dev/null
wait "$lp"; rc=$?
sed 's/^/# /' "$T/trunc.log"
[ $rc -eq 1 ] && grep -q "$T/v16.dat: the file shrank while it was read (SIGBUS at byte" "$T/trunc.log"
ok $? "truncated while loading: exit 1 naming the file (no SIGBUS death)"
[ ! -e "$seg" ]; ok $? "... its segment is removed"
timeout 10 tail --pid="$rp" -f /dev/null
wait "$rp"; rrc=$?
sed 's/^/# rc: /' "$T/rc.log"
[ $rrc -ne 0 ] && grep -q "loading .*v16.dat" "$T/rc.log" && grep -q "shrank while it was read" "$T/rc.log"
ok $? "the waiting raycaster heard 'loading', then the loader's reason (exit $rrc)"
stages_stop
stages_check_left "loader faults" "$T/" "^rtpara-$uid-(sm|tr)$$" "$T/run"
exit $((tap_failed > 0))
