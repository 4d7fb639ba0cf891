#!/usr/bin/env bash
# tests/net/sshd.sh: sshd on loopback on a free port with its own host key
# and a test user key; BatchMode ssh works with the key, not without it;
# the daemon goes down leaving nothing behind.
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/harness.sh"
h_need_root "the sshd harness" || exit 0
h_need_cmd sshd openssh-server || exit 1
h_init sshd
dir=$H_DIR

check "sshd up on 127.0.0.1 with its own host key" h_sshd_start
check "ssh -o BatchMode=yes -p PORT -i KEY localhost true" \
    ssh -o BatchMode=yes -o StrictHostKeyChecking=no -o UserKnownHostsFile=/dev/null \
    -o LogLevel=ERROR -o IdentitiesOnly=yes -p "$H_SSH_PORT" -i "$H_SSH_KEY" localhost true
out=$(RTP_PROBE=42 ssh $H_SSH_OPTS -o SendEnv=RTP_PROBE 127.0.0.1 'echo "$RTP_PROBE:$PWD"')
check "remote command runs and RTP_* variables pass ($out)" test "${out%%:*}" = 42
ssh-keygen -q -t ed25519 -N '' -f "$H_DIR/other_key"
if ssh -F /dev/null -o BatchMode=yes -o StrictHostKeyChecking=no \
    -o UserKnownHostsFile=/dev/null -o LogLevel=ERROR -o IdentitiesOnly=yes \
    -p "$H_SSH_PORT" -i "$H_DIR/other_key" localhost true 2>/dev/null; then
    fail "a key not in authorized_keys is refused"
else
    pass "a key not in authorized_keys is refused"
fi
pids=("${H_PIDS[@]}")
h_teardown
check "sshd stopped (${pids[*]})" h_gone "${pids[@]}"
left=$(h_leftovers "$dir")
check "nothing left running from $dir${left:+: $left}" test -z "$left"
check "work dir removed" test ! -e "$dir"
exit $((tap_failed > 0))
