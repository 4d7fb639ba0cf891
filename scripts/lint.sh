#!/usr/bin/env bash
# make lint: clang-format check, cppcheck and clang-tidy over rtpara's C
# sources (clang-format and clang-tidy also over its two C++ files, the GDCM
# ones). Exits non-zero on any finding.
set -u
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root" || exit 1
mapfile -t srcs < <(git ls-files '*.c' '*.h' '*.cpp' | grep -v '^tests/fuzz/corpus/')
mapfile -t csrcs < <(printf '%s\n' "${srcs[@]}" | grep '\.c$')
rc=0
echo "== clang-format (${#srcs[@]} files)"
if ! clang-format --dry-run --Werror "${srcs[@]}" 2>"${TMPDIR:-/tmp}/rtp-fmt.$$"; then
    grep -c 'clang-formatted' "${TMPDIR:-/tmp}/rtp-fmt.$$" | sed 's/^/formatting findings: /'
    grep 'clang-formatted' "${TMPDIR:-/tmp}/rtp-fmt.$$" | cut -d: -f1 | sort -u | sed 's/^/  /'
    rc=1
fi
rm -f "${TMPDIR:-/tmp}/rtp-fmt.$$"
echo "== cppcheck"
cppcheck --quiet --error-exitcode=1 --std=c11 --enable=warning,portability,performance \
    --suppress=missingIncludeSystem --inline-suppr -I. -D_GNU_SOURCE "${csrcs[@]}" || rc=1
echo "== clang-tidy"
checks='-*,bugprone-*,-bugprone-easily-swappable-parameters,-bugprone-reserved-identifier,'
checks+='-bugprone-narrowing-conversions,-bugprone-implicit-widening-of-multiplication-result,'
checks+='-bugprone-assignment-in-if-condition,clang-analyzer-*,'
checks+='-clang-analyzer-security.insecureAPI.DeprecatedOrUnsafeBufferHandling,'
checks+='-clang-analyzer-security.insecureAPI.strcpy,performance-*,portability-*,'
# clang-analyzer 14 reports every va_start/vsnprintf pair as uninitialized.
checks+='-clang-analyzer-valist.Uninitialized,'
# The tests compare framelets bit for bit on purpose (skipping must change
# no pixel), which this check flags for floats.
checks+='-bugprone-suspicious-memory-comparison'
clang-tidy --quiet --warnings-as-errors='*' --checks="$checks" "${csrcs[@]}" -- \
    -std=c11 -D_GNU_SOURCE -I. -isystem /usr/include/nifti 2>/dev/null || rc=1
mapfile -t cxxsrcs < <(printf '%s\n' "${srcs[@]}" | grep '\.cpp$')
clang-tidy --quiet --warnings-as-errors='*' --checks="$checks" "${cxxsrcs[@]}" -- \
    -std=c++17 -D_GNU_SOURCE -I. -isystem /usr/include/nifti -isystem /usr/include/gdcm-3.0 \
    2>/dev/null || rc=1
[ $rc -eq 0 ] && echo "lint: clean"
exit $rc
