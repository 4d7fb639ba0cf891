#!/usr/bin/env bash
# rtp-loader benchmark: load a 512^3 u16 seed raw volume (256 MiB, in /tmp,
# deleted afterwards) against `cat FILE > /dev/null` (warm cache, best of
# 3), peak RSS, and BRICK_REQ round trips of a 256^3 brick over shm (ipc)
# and inline (tcp loopback). Prints a table with the targets.
set -u
# shellcheck source=tests/lib/tap.sh
. "$(dirname "$0")/../lib/tap.sh"
# shellcheck source=tests/bench/benchlib.sh
. "$(dirname "$0")/benchlib.sh"
root=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
B=${RTP_BIN:-$root/bin}
N=${RTP_BENCH_LOADER_N:-512}
BS=${RTP_BENCH_LOADER_BRICK:-256}
T=$(mktemp -d /tmp/rtp-bench-loader.XXXXXX)
F=$T/vol512.raw
pids=()
# plain tcp on loopback (proto/curve.h refuses tcp without CURVE otherwise)
export RTP_INSECURE=1
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; wait "$p" 2>/dev/null; done; rm -rf "$T"; }
trap cleanup EXIT
now() { date +%s%N; }

"$B/loader-bench-mkvol" "$F" "$N" || { fail "write the volume"; exit 1; }
fbytes=$(stat -c %s "$F")
cat "$F" >/dev/null; cat "$F" >/dev/null
best_cat=999999999999; cat_cpu=
for _ in 1 2 3; do
    t0=$(now); /usr/bin/time -f 'cpu %U %S' -o "$T/cat.time" cat "$F" >/dev/null; t1=$(now)
    (( t1 - t0 < best_cat )) && best_cat=$((t1 - t0)) &&
        cat_cpu=$(awk '{printf "%.0f", ($2 + $3) * 1000}' "$T/cat.time")
done
bench_load "$F" "$T" || { fail "rtp-loader --load-only ($BENCH_LOAD_ERR)"; cat "$T/time.err"; exit 1; }
best_load=$BENCH_LOAD_NS load_ms=$BENCH_LOAD_MS rss=$BENCH_LOAD_RSS_KB
/usr/bin/time -f 'cpu %U %S' -o "$T/cpu.out" "$B/rtp-loader" --load-only --session bench$$-c "$F" >/dev/null 2>&1
load_cpu=$(awk '{printf "%.0f", ($2 + $3) * 1000}' "$T/cpu.out")
ratio=$(awk -v a="$best_load" -v b="$best_cat" 'BEGIN{printf "%.2f", a/b}')
rss_mib=$((rss / 1024))
quant=$((fbytes / 2))
rss_target=$(( (fbytes + quant) / 1048576 + 64 ))

# brick round trips
sess=benchb$$
"$B/rtp-loader" --bind "ipc://$T/loader" --session "$sess" "$F" 2>"$T/l1.err" & pids+=($!)
for _ in $(seq 400); do [ -S "$T/loader" ] && grep -q ' ms)' "$T/l1.err" && break; sleep 0.05; done
shm_out=$("$B/loader-bench-brick" "ipc://$T/loader" shm "$BS" 200)
kill "${pids[0]}"; wait "${pids[0]}" 2>/dev/null; pids=()
port=$(( 20000 + $$ % 20000 ))
"$B/rtp-loader" --bind "tcp://127.0.0.1:$port" --session "$sess" "$F" 2>"$T/l2.err" & pids+=($!)
for _ in $(seq 400); do grep -q ' ms)' "$T/l2.err" && break; sleep 0.05; done
sleep 0.2
inl_out=$("$B/loader-bench-brick" "tcp://127.0.0.1:$port" inline "$BS" 10)
shm_ms=$(awk '{print $2}' <<<"$shm_out"); shm_bytes=$(awk '{print $5}' <<<"$shm_out")
inl_ms=$(awk '{print $2}' <<<"$inl_out"); inl_bytes=$(awk '{print $5}' <<<"$inl_out")
gbs=$(awk -v b="$inl_bytes" -v m="$inl_ms" 'BEGIN{ if (m > 0) printf "%.2f", b/(m/1000)/1e9; else print "?"}')

target() { # VALUE LIMIT: "met" when VALUE <= LIMIT, else "MISSED"
    awk -v a="$1" -v b="$2" 'BEGIN{print (a <= b) ? "met" : "MISSED"}'; }
printf '%-38s %14s %14s %s\n' "rtp-loader bench (${N}^3 u16, $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg))" value target result
printf '%-38s %11.1f ms %14s\n' "cat FILE > /dev/null (warm, best of 3)" "$(awk -v a="$best_cat" 'BEGIN{print a/1e6}')" ""
printf '%-38s %11s ms %14s\n' "  cat CPU (user+sys)" "$cat_cpu" ""
printf '%-38s %11.1f ms %14s\n' "rtp-loader --load-only, whole process" "$(awk -v a="$best_load" 'BEGIN{print a/1e6}')" ""
printf '%-38s %11s ms %14s\n' "  loader CPU (user+sys, all threads)" "$load_cpu" ""
printf '%-38s %11s ms %14s\n' "  of which read+quantize (load_ms)" "$load_ms" ""
printf '%-38s %13sx %13s %s\n' "load / cat" "$ratio" "<= 1.3x" "$(target "$ratio" 1.3)"
printf '%-38s %10s MiB %10s MiB %s\n' "peak RSS" "$rss_mib" "<= $rss_target" "$(target "$rss_mib" "$rss_target")"
printf '%-38s %11s ms %14s %s\n' "BRICK ${BS}^3 shm round trip (median)" "$shm_ms" "<= 1 ms" "$(target "$shm_ms" 1)"
printf '%-38s %8s bytes %14s\n' "  shm reply size (no voxels copied)" "$shm_bytes" ""
printf '%-38s %11s ms %14s\n' "BRICK ${BS}^3 inline tcp (median)" "$inl_ms" ""
printf '%-38s %9s GB/s %14s\n' "  inline throughput" "$gbs" "report"
