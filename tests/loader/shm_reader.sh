#!/usr/bin/env bash
# tests/loader/shm_reader.sh: the shared-memory contract end to end — a
# raycaster behind a real rtp-loader maps the segment and takes it (no
# fallback); with the segment's header forged in place (ready 0, bad magic,
# a type other than the BRICK's, sizes beyond the segment) it refuses the
# segment naming it, the field and the value, asks for the brick INLINE and
# still renders the recorded frames; with the header restored, no fallback.
set -u
BIN=${RTP_BIN:-$(cd "$(dirname "$0")/../.." && pwd)/bin}
T=${RTP_TMP:-/tmp}/shm-reader.$$
mkdir -p "$T/run" && chmod 700 "$T/run"
sess=shmr$$
seg=/dev/shm/rtpara-$(id -u)-$sess
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
    [ -n "${KEEP:-}" ] || rm -rf "$T"
}
trap cleanup EXIT
ok() { if [ "$1" -eq 0 ]; then echo "ok - $2"; else echo "not ok - $2"; fi; }
ep() { echo "ipc://$T/run/$1"; }
# poke OFFSET BYTES: overwrites header bytes of the live segment
poke() { printf "$2" | dd of="$seg" bs=1 seek="$1" conv=notrunc status=none; }

"$BIN/rc-mkcase" "$T/sphere.dat" "$T/case.rtprec"
ok $? "rc-mkcase wrote the volume and the recorded case"
"$BIN/rtp-loader" -q false --session "$sess" --bind "$(ep loader)" "$T/sphere.dat" \
    2>"$T/loader.log" &
pids+=($!)
for _ in $(seq 100); do [ -e "$seg" ] && [ -S "$T/run/loader" ] && break; sleep 0.05; done
[ -e "$seg" ]
ok $? "the loader's segment $seg exists"

# render NAME: one raycaster process through the recorded case
render() {
    "$BIN/rtp-raycaster" --rank 0 --loader "$(ep loader)" --framereq "$(ep pub$1)" \
        --framelet "$(ep fl$1)" --ctl "$(ep ctl$1)" 2>"$T/rc-$1.log" &
    local rc=$!
    timeout 60 "$BIN/rtp-replay" --play "$T/case.rtprec" --check \
        --tolerance color=2,depth=1e-5,curv=2e-2,frac=0.005 --timeout-ms 20000 \
        --socket framereq=pub,bind,"$(ep pub$1)" --socket framelet=pull,bind,"$(ep fl$1)" \
        --socket ctl=pull,bind,"$(ep ctl$1)" --await-hello 1 --hello-channel ctl \
        >"$T/replay-$1.log" 2>&1
    local st=$?
    kill -TERM "$rc"
    wait "$rc"
    [ $st -eq 0 ] || sed 's/^/# /' "$T/replay-$1.log" | head -8
    return $st
}

render genuine
ok $? "genuine segment: recorded frames replay"
! grep -q "INLINE" "$T/rc-genuine.log"
ok $? "genuine segment: the raycaster takes it, no INLINE fallback ($(head -1 "$T/rc-genuine.log"))"

# forged NAME OFFSET BYTES EXPECTED...: forges the header bytes at OFFSET,
# renders, puts the saved bytes back, and looks for EXPECTED on stderr
forged() {
    local name=$1 off=$2 bytes=$3
    shift 3
    local n
    n=$(printf "$bytes" | wc -c)
    dd if="$seg" of="$T/saved" bs=1 skip="$off" count="$n" status=none
    poke "$off" "$bytes"
    render "$name"
    ok $? "$name: recorded frames still replay (bricks INLINE)"
    dd if="$T/saved" of="$seg" bs=1 seek="$off" conv=notrunc status=none
    local line all=0
    line=$(grep -m1 "asking for INLINE" "$T/rc-$name.log")
    for want in "shared memory /rtpara-$(id -u)-$sess" "$@" "asking for INLINE"; do
        [[ $line == *"$want"* ]] || all=1
    done
    ok $all "$name: refused naming the segment and the field: ${line:-nothing on stderr}"
}
forged "not ready" 88 '\0\0\0\0' "ready 0" "not finished"
forged "bad magic" 0 'RTPSHMxx' "magic 'RTPSHMxx'"
forged "type other than the BRICK's" 44 '\4\0\0\0' "type i16, want u16"
forged "type against voxel_size" 44 '\5\0\0\0' "voxel_size 2" "type f32"
forged "sizes beyond the segment" 56 '\377\1\0\0' "sizes" "need" "segment_size is"

render restored
! grep -q "INLINE" "$T/rc-restored.log"
ok $? "restored header: taken again without fallback"
