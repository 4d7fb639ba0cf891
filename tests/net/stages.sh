#!/usr/bin/env bash
# tests/net/stages.sh: the real stages over tcp:// — plain tcp refused with
# a message saying how to enable CURVE, RTP_INSECURE only on loopback, a
# world-readable secret key named, and a raycaster holding a key outside
# the allowlist gets nothing from the loader (which logs it and goes on).
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/harness.sh"
B=${RTP_BIN:?run through make check}
h_init stages
vol=$H_DIR/v.dat
"$B/rtp-phantom" --kind sphere --out "$vol" --sizes 32x32x32 --type u8 --quiet
port=$(h_free_port)
L() { timeout 20 "$B/rtp-loader" --bind "$1" "$vol"; }

out=$(env -u RTP_CURVE_DIR -u RTP_INSECURE timeout 20 "$B/rtp-loader" --bind "tcp://127.0.0.1:$port" "$vol" 2>&1); st=$?
check "loader: plain tcp bind refused (exit $st): $(tail -1 <<<"$out")" \
    bash -c "[ $st -ne 0 ] && [ $st -ne 124 ] && grep -q 'RTP_CURVE_DIR' <<<\"\$1\" && grep -q 'tcp://127.0.0.1:$port' <<<\"\$1\"" _ "$out"
out=$(RTP_INSECURE=1 L "tcp://0.0.0.0:$port" 2>&1); st=$?
check "loader: RTP_INSECURE=1 on 0.0.0.0 refused (exit $st)" \
    bash -c "[ $st -ne 0 ] && [ $st -ne 124 ] && grep -q 'loopback' <<<\"\$1\"" _ "$out"
RTP_INSECURE=1 h_bg loader-insecure "$B/rtp-loader" --bind "tcp://127.0.0.1:$port" "$vol"
check "loader: RTP_INSECURE=1 on 127.0.0.1 serves" \
    h_wait 10 bash -c "grep -q 'seed-raw' '$H_DIR/loader-insecure.log' && (exec 3<>/dev/tcp/127.0.0.1/$port)"
h_stop_pid "$H_PID_loader_insecure"

"$B/rtp-keygen" --dir "$H_DIR/keys" --peers 2
chmod 644 "$H_DIR/keys/server.key"
out=$(RTP_CURVE_DIR=$H_DIR/keys L "tcp://127.0.0.1:$port" 2>&1); st=$?
check "loader: world-readable server.key refused naming it (exit $st)" \
    bash -c "[ $st -ne 0 ] && [ $st -ne 124 ] && grep -q '$H_DIR/keys/server.key: mode 0644' <<<\"\$1\"" _ "$out"
chmod 600 "$H_DIR/keys/server.key"

RTP_CURVE_DIR=$H_DIR/keys h_bg loader "$B/rtp-loader" --bind "tcp://127.0.0.1:$port" "$vol"
h_wait 10 grep -q 'seed-raw' "$H_DIR/loader.log"
"$B/rtp-keygen" --dir "$H_DIR/other" --peers 1
cp "$H_DIR/keys/server.pub" "$H_DIR/other/server.pub"
out=$(RTP_CURVE_DIR=$H_DIR/other timeout 5 "$B/rtp-raycaster" --rank 0 \
    --loader "tcp://127.0.0.1:$port" --loader-timeout 1500 \
    --framereq "ipc://$H_DIR/fr" --framelet "ipc://$H_DIR/fl" --ctl "ipc://$H_DIR/ctl" 2>&1)
check "raycaster with a key outside the allowlist gets no VOLUME_INFO: $(head -1 <<<"$out")" \
    bash -c "grep -q 'VOLUME_INFO_REQ' <<<\"\$1\"" _ "$out"
check "the loader logged the refused key" \
    grep -qF "CURVE: refused peer 127.0.0.1 with client key $(head -c 8 "$H_DIR/other/client-0.pub")" "$H_DIR/loader.log"
check "the loader is still serving" h_alive "$H_PID_loader"
h_teardown
exit $((tap_failed > 0))
