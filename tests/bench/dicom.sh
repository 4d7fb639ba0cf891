#!/usr/bin/env bash
# DICOM bench (issue 15): a 512x512x400 i16 head phantom written by
# rtp-phantom as a DICOM series (uncompressed, and JPEG lossless) and as NRRD
# (the same voxels), each loaded by `rtp-loader --load-only` (warm cache,
# best of 3): whole-process time, load_ms and peak RSS. Target: the
# uncompressed series loads in <= 2x the NRRD's time. Files live in a
# fresh /tmp folder, removed afterwards. RTP_BENCH_DICOM_SIZES overrides.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
# shellcheck source=tests/bench/benchlib.sh
. "$(dirname "$0")/benchlib.sh"
root=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
B=${RTP_BIN:-$root/bin}
S=${RTP_BENCH_DICOM_SIZES:-512x512x400}
T=$(mktemp -d /tmp/rtp-bench-dicom.XXXXXX)
trap 'rm -rf "$T"' EXIT
now() { date +%s%N; }
ph() { "$B/rtp-phantom" --kind head --sizes "$S" --type i16 --spacing 0.5,0.5,0.6 --quiet "$@"; }
t0=$(now)
ph --out "$T/v.nrrd" && ph --out "$T/raw/" && ph --out "$T/jpg/" --dicom-syntax jpeg-lossless ||
    { fail "rtp-phantom could not write the $S volumes"; exit 1; }
gen_s=$(awk -v a="$t0" -v b="$(now)" 'BEGIN{printf "%.1f", (b-a)/1e9}')
same=$("$B/loader-volcmp" "$T/raw" "$T/v.nrrd" 2>/dev/null)
[ "$same" = same ]; ok $? "the DICOM series holds the NRRD's voxels ($same)"

# load NAME PATH: best of 3 warm loads into best_ms[NAME] load_ms[NAME] rss_kb[NAME]
declare -A best_ms load_ms rss_kb
load() {
    local name=$1 path=$2
    cat "$path"/* "$path" >/dev/null 2>&1
    bench_load "$path" "$T" || { fail "rtp-loader --load-only $path ($BENCH_LOAD_ERR)"; return 1; }
    best_ms[$name]=$(awk -v a="$BENCH_LOAD_NS" 'BEGIN{printf "%.1f", a/1e6}')
    load_ms[$name]=$BENCH_LOAD_MS
    rss_kb[$name]=$BENCH_LOAD_RSS_KB
}
load nrrd "$T/v.nrrd" && load raw "$T/raw" && load jpg "$T/jpg" || exit 1
ratio() { awk -v a="$1" -v b="$2" 'BEGIN{printf "%.2f", a/b}'; }
r_raw=$(ratio "${best_ms[raw]}" "${best_ms[nrrd]}")
r_jpg=$(ratio "${best_ms[jpg]}" "${best_ms[nrrd]}")
mib() { echo $(( $1 / 1024 )); }
dsize() { du -sm "$1" | cut -f1; }
printf '%-44s %10s %10s %9s %s\n' "rtp-loader DICOM bench ($S i16, $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg))" "process" "load_ms" "peak RSS" ""
printf '%-44s %7s ms %7s ms %5s MiB\n' "NRRD raw ($(dsize "$T/v.nrrd") MiB)" "${best_ms[nrrd]}" "${load_ms[nrrd]}" "$(mib "${rss_kb[nrrd]}")"
printf '%-44s %7s ms %7s ms %5s MiB  %sx NRRD (target <= 2x: %s)\n' "DICOM uncompressed ($(ls "$T/raw" | wc -l) files, $(dsize "$T/raw") MiB)" \
    "${best_ms[raw]}" "${load_ms[raw]}" "$(mib "${rss_kb[raw]}")" "$r_raw" \
    "$(awk -v a="$r_raw" 'BEGIN{print (a <= 2) ? "met" : "MISSED"}')"
printf '%-44s %7s ms %7s ms %5s MiB  %sx NRRD (report)\n' "DICOM JPEG lossless ($(dsize "$T/jpg") MiB)" \
    "${best_ms[jpg]}" "${load_ms[jpg]}" "$(mib "${rss_kb[jpg]}")" "$r_jpg"
echo "(writing the three volumes took $gen_s s; a shared machine: compare within one run)"
