#!/usr/bin/env bash
# tests/bench/net.sh (make bench): FRAMELET throughput over tcp loopback,
# plain and with CURVE, from 4 senders into one decoding PULL, and what it
# costs per frame at 512x512 with 4 raycasters (screen: 4 tiles of 512x128;
# object: 4 whole-image framelets). Env: BENCH_NET_SECONDS (default 2),
# BENCH_NET_IO_THREADS (the receiver's ZeroMQ I/O threads, default 1),
# BENCH_NET_PIPELINE=0 to skip the pipeline runs (they need root for sshd).
# Exits non-zero only when something fails to run; targets are reported.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
root=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
B=${RTP_BIN:-$root/bin}
secs=${BENCH_NET_SECONDS:-2}
[ -x "$B/bench-net" ] || { fail "$B/bench-net missing (make first)"; exit 1; }
echo "# machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg) (shared with other work)"
printf '# %-7s %-6s %9s %12s %9s %6s %10s\n' decomp mode "GB/s" "frame bytes" "ms/frame" lost "CURVE +ms"
status=0
for dc in screen object; do
    args=(--size 512x512 --ranks 4 --seconds "$secs")
    [ "$dc" = object ] && args+=(--object)
    out=$("$B/bench-net" "${args[@]}") || {
        fail "bench-net $dc failed"; status=1; continue; }
    declare -A g=() f=() l=()
    fb=0
    while read -r line; do
        mode=$(sed -n 's/.*mode=\([a-z]*\).*/\1/p' <<<"$line")
        g[$mode]=$(sed -n 's/.*gbps=\([0-9.]*\).*/\1/p' <<<"$line")
        f[$mode]=$(sed -n 's/.*frame_ms=\([0-9.]*\).*/\1/p' <<<"$line")
        fb=$(sed -n 's/.*frame_bytes=\([0-9]*\).*/\1/p' <<<"$line")
        l[$mode]=$(sed -n 's/.*lost=\([0-9]*\).*/\1/p' <<<"$line")
    done <<<"$out"
    extra=$(awk -v a="${f[curve]}" -v b="${f[plain]}" 'BEGIN { printf "%.2f", a - b }')
    printf '  %-7s %-6s %9s %12s %9s %6s\n' "$dc" plain "${g[plain]}" "$fb" "${f[plain]}" "${l[plain]}"
    printf '  %-7s %-6s %9s %12s %9s %6s %10s\n' "$dc" curve "${g[curve]}" "$fb" "${f[curve]}" "${l[curve]}" "$extra"
    for m in plain curve; do
        [ "${l[$m]:-0}" -gt 0 ] && echo "# $dc $m: ${l[$m]} framelets lost (a connection dropped; see bench-net's stderr)"
    done
    # target: CURVE keeps the network below a 10 fps budget share (screen
    # space at 512^2 under 10 ms per frame, object space under 40 ms)
    lim=10; [ "$dc" = object ] && lim=40
    if awk -v a="${f[curve]}" -v l=$lim 'BEGIN { exit !(a <= l) }'; then
        echo "# target met: $dc 512x512, 4 raycasters: CURVE ${f[curve]} ms per frame (target <= $lim ms), plain ${f[plain]} ms"
    else
        echo "# target MISSED: $dc 512x512, 4 raycasters: CURVE ${f[curve]} ms per frame (target <= $lim ms), plain ${f[plain]} ms"
    fi
done

# --- the whole pipeline at 512x512 with 4 raycasters: local (ipc) against
# ssh mode over loopback (tcp + CURVE), same volume and camera path
if [ "$(id -u)" = 0 ] && [ "${BENCH_NET_PIPELINE:-1}" = 1 ] && command -v sshd >/dev/null; then
    export RTP_ROOT=$root RTP_BIN=$B RTP_TMP=${RTP_TMP:-$(mktemp -d /tmp/rtp-bench-net.XXXXXX)}
    # shellcheck source=tests/net/harness.sh
    source "$root/tests/net/harness.sh"
    h_init bench-net
    h_launcher >/dev/null
    "$B/rtp-phantom" --kind torus --out "$H_DIR/v.dat" --sizes 128x128x128 --type u8 --quiet
    h_sshd_start >/dev/null || { fail "sshd for the pipeline bench"; exit 1; }
    export RTP_SSH_OPTS="-F $H_SSH_CONFIG"
    frames=${BENCH_NET_FRAMES:-10}
    echo "# pipeline, 512x512, 4 raycasters, $frames frames (rtp-snap median fps)"
    for dc in screen object; do
        for mode in local ssh; do
            args=()
            [ $mode = ssh ] && args=(--launch ssh --hosts localhost,127.0.0.1)
            line=$("$H_LAUNCHER" "${args[@]}" -r 4 -t $dc -s 128x128x128 -i "$H_DIR/v.dat" -w 512x512 \
                -a --no-files --frames "$frames" --timeout-ms 60000 2>&1 | grep 'median' | tail -1)
            fps=$(sed -n 's/.*median \([0-9.]*\) fps.*/\1/p' <<<"$line")
            lat=$(sed -n 's/.*median frame latency \([0-9.]*\) ms.*/\1/p' <<<"$line")
            printf '  %-7s %-6s %8s fps %9s ms latency\n' "$dc" "$mode" "${fps:-?}" "${lat:-?}"
            [ -n "$fps" ] || status=1
        done
    done
else
    skip "pipeline runs: they need root, sshd and BENCH_NET_PIPELINE=1 (the default)"
fi
exit $status
