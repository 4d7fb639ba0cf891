# tests/lib/tap.sh: the TAP helpers every shell test sources, so that each
# check prints one numbered line and scripts/run-tests.sh can count passes,
# failures and skips apart.
# shellcheck shell=bash
#
#   check WHAT CMD [ARG...]  runs CMD; "ok N - WHAT" when it exits 0,
#                            "not ok N - WHAT" otherwise.
#   ok STATUS WHAT           the same for a status already computed, usually
#                            the $? of the line before:
#                                [ -s "$f" ]; ok $? "$f written"
#   pass WHAT / fail WHAT    a pass / a failure the caller decided (the
#                            branches of an if or a case).
#   skip WHY                 a check that cannot run here (not root, ...):
#                            "ok N - # SKIP WHY", neither a pass nor a failure.
#
# Each returns 0 for a pass or a skip and 1 for a failure, so that
# `check ... || exit 1` stops a test at a missing precondition. A STATUS
# that is not a number is a failure.
# tap_failed counts the failures so far: `exit $((tap_failed > 0))`.
# Descriptions are printed as given.

[ -n "${tap_sh_loaded:-}" ] && return 0
tap_sh_loaded=1
tap_count=0
tap_failed=0

pass() {
    tap_count=$((tap_count + 1))
    printf 'ok %d - %s\n' "$tap_count" "$*"
}

fail() {
    tap_count=$((tap_count + 1))
    tap_failed=$((tap_failed + 1))
    printf 'not ok %d - %s\n' "$tap_count" "$*"
    return 1
}

skip() {
    tap_count=$((tap_count + 1))
    printf 'ok %d - # SKIP %s\n' "$tap_count" "$*"
}

ok() {
    local st=$1
    shift
    if [ "$st" -eq 0 ] 2>/dev/null; then pass "$@"; else fail "$@"; fi
}

check() {
    local what=$1
    shift
    "$@"
    ok $? "$what"
}
