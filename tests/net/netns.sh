#!/usr/bin/env bash
# tests/net/netns.sh: two network namespaces on a bridge (a switch in a
# third namespace) act as separate hosts .11 and .12 of a 10.77.N.0/24
# (N from the PID), each with its own sshd; ssh reaches each, the hosts
# reach each other, and
# teardown leaves no namespace, link or daemon.
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/harness.sh"
h_need_root "the namespace harness" || exit 0
h_need_cmd sshd openssh-server && h_need_cmd ip iproute2 || exit 1
h_init netns
dir=$H_DIR

check "switch namespace linked to this host" h_netns_switch
addrs=()
for i in 1 2; do
    check "host namespace $i on the switch" h_netns_host "$i"
    ns[i]=$H_NS
    addrs+=("$H_NS_ADDR")
    check "sshd in ${ns[i]} on $H_NS_ADDR" h_sshd_start "${ns[i]}" "$H_NS_ADDR"
done
for a in "${addrs[@]}"; do
    got=$(ssh $H_SSH_OPTS "$a" "ip -o -4 addr show dev eth0" 2>&1 | awk '{print $4}')
    check "ssh $a lands in the namespace that owns $a ($got)" test "$got" = "$a/24"
done
check "host 1 reaches host 2 over ssh" \
    ip netns exec "${ns[1]}" ssh $H_SSH_OPTS "${addrs[1]}" true
left_ns=$(ip netns list | awk '{print $1}' | grep -c -- "-$$\$")
check "three namespaces of this run exist ($left_ns)" test "$left_ns" -eq 3
pids=("${H_PIDS[@]}")
h_teardown
check "sshds stopped (${pids[*]})" h_gone "${pids[@]}"
left=$(h_leftovers "$dir")
check "no namespace, link or process left${left:+: $left}" test -z "$left"
check "$H_NET.1 gone from this host" bash -c "! ip -o addr | grep -qF ' $H_NET.1/'"
check "work dir removed" test ! -e "$dir"
exit $((tap_failed > 0))
