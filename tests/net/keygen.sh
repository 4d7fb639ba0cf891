#!/usr/bin/env bash
# tests/net/keygen.sh: the rtp-keygen CLI — a key directory with the right
# files and modes, clear errors for bad flags, no overwrite without --force.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
B=${RTP_BIN:?run through make check}
T=$(mktemp -d "${RTP_TMP:-/tmp}/net-keygen.XXXXXX")
trap 'rm -rf "$T"' EXIT

check "--help exits 0 and names --peers" bash -c "'$B/rtp-keygen' --help | grep -q -- --peers"
out=$("$B/rtp-keygen" 2>&1); st=$?; out=${out%%$'\n'*}
check "no --dir: exit 2, '$out'" bash -c "[ $st -eq 2 ] && grep -q 'dir DIR is required' <<<\"\$1\"" _ "$out"
out=$("$B/rtp-keygen" --dir "$T/k" --peers 0 2>&1); st=$?
check "--peers 0 refused: '$out'" bash -c "[ $st -eq 2 ] && grep -q -- \"--peers '0'\" <<<\"\$1\"" _ "$out"
out=$("$B/rtp-keygen" --dir "$T/k" --peers x3 2>&1); st=$?
check "--peers x3 refused (exit $st)" test $st -eq 2
check "makes a directory for 4 peers" "$B/rtp-keygen" --dir "$T/k" --peers 4
check "directory mode 700" test "$(stat -c %a "$T/k")" = 700
modes=$(stat -c %a "$T/k"/*.key | sort -u | tr '\n' ' ')
check "secret keys mode 600 ($modes)" test "$modes" = "600 "
check "server and 4 client keypairs" test "$(ls "$T/k" | grep -c '\.pub$')" -eq 5
check "allowlist of the 4 client public keys" \
    test "$(grep -vc '^#' "$T/k/allowlist")" -eq 4
check "allowlist lines are the client-N.pub keys" \
    bash -c "for i in 0 1 2 3; do grep -qxF -e \"\$(cat '$T/k'/client-\$i.pub) # client-\$i\" '$T/k/allowlist' || exit 1; done"
check "keys are 40 Z85 characters" bash -c "[ \$(head -c 40 '$T/k/server.key' | wc -c) -eq 40 ] && [ \$(wc -c <'$T/k/server.key') -eq 41 ]"
old=$(cat "$T/k/server.pub")
out=$("$B/rtp-keygen" --dir "$T/k" 2>&1); st=$?
check "existing keys not overwritten without --force: '$out'" \
    bash -c "[ $st -eq 1 ] && grep -q -- --force <<<\"\$1\" && [ \"\$(cat '$T/k/server.pub')\" = '$old' ]" _ "$out"
check "--force replaces them" bash -c "'$B/rtp-keygen' --dir '$T/k' --force && [ \"\$(cat '$T/k/server.pub')\" != '$old' ]"
out=$("$B/rtp-keygen" --dir "$T/no/such/parent" 2>&1); st=$?
check "unwritable place named: '$out'" bash -c "[ $st -eq 1 ] && grep -q '$T/no/such/parent' <<<\"\$1\"" _ "$out"
exit $((tap_failed > 0))
