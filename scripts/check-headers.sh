#!/usr/bin/env bash
# Every header compiles on its own (sokol's tests/compile): one "ok" line per
# header. Usage: check-headers.sh [CC]
set -u
cc=${1:-cc}
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root" || exit 1
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail=0
for h in $(git ls-files '*.h' 2>/dev/null || find . -name '*.h'); do
    case $h in tests/fuzz/corpus/*) continue;; esac
    printf '#include "%s"\n#include "%s"\nint rtp_header_check_dummy;\n' "$h" "$h" >"$tmp/t.c"
    if "$cc" -std=c11 -D_GNU_SOURCE -Wall -Wextra -Wpedantic -Werror -I. \
        -isystem /usr/include/nifti -fsyntax-only "$tmp/t.c" 2>"$tmp/err"; then
        echo "ok - header $h compiles alone and twice"
    else
        echo "not ok - header $h compiles alone and twice"; sed 's/^/    /' "$tmp/err" | head -5
        fail=1
    fi
done
exit $fail
