#!/usr/bin/env bash
# Build and run every fuzz harness for a bounded time:
#     tests/fuzz/run.sh [SECONDS_EACH] [HARNESS...]
# SECONDS_EACH defaults to 60 (CI); a long local run is `tests/fuzz/run.sh 3600`.
# Environment: ISECT_FUZZ_BUILD (build dir, default build-fuzz),
# ISECT_FUZZ_JOBS (harnesses run at once, default 1).
# First every committed crasher (tests/fuzz/crashers/<harness>-*) is re-run,
# then each harness fuzzes from the seeds of make_corpus.sh plus its
# accumulated corpus (kept in the build dir).  Fails on any crash, leak,
# sanitizer report, timeout or differential disagreement; the input that
# triggered it is saved as BUILD/artifacts/<harness>-crash-* (commit it to
# tests/fuzz/crashers/ as <harness>-<name> once fixed).
set -euo pipefail
cd "$(dirname "$0")/../.."
secs=${1:-60}
shift || true
harnesses=("$@")
[ ${#harnesses[@]} -gt 0 ] || harnesses=(fuzz_obj fuzz_ply fuzz_rays fuzz_scene)
build=${ISECT_FUZZ_BUILD:-build-fuzz}
jobs=${ISECT_FUZZ_JOBS:-1}

CC=clang cmake -S . -B "$build" -DISECT_FUZZ=ON -DISECT_BUILD_TOOLS=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" -j"$(nproc)" --target "${harnesses[@]}" >/dev/null
tests/fuzz/make_corpus.sh "$build/fuzz-seeds" >/dev/null
mkdir -p "$build/artifacts"

seeds_of() { case $1 in fuzz_obj) echo obj;; fuzz_ply) echo ply;; fuzz_rays) echo rays;; *) echo scene;; esac; }

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

run_one() {
    local h=$1 bin=$build/fuzz/$1 log=$build/artifacts/$1.log
    local crashers=(tests/fuzz/crashers/"$h"-*)
    if [ -e "${crashers[0]}" ]; then
        if ! "$bin" "${crashers[@]}" >"$log.regress" 2>&1; then
            echo "FAIL $h: a committed crasher fails again (see $log.regress)"
            return 1
        fi
    fi
    local corpus=$build/fuzz-corpus/$h
    mkdir -p "$corpus"
    local t0=$SECONDS
    if "$bin" -max_total_time="$secs" -timeout=20 -rss_limit_mb=2560 -max_len=8192 \
        -print_final_stats=1 -artifact_prefix="$build/artifacts/$h-" \
        "$corpus" "$build/fuzz-seeds/$(seeds_of "$h")" >"$log" 2>&1; then
        local runs
        runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
        echo "ok   $h: $((SECONDS - t0)) s, $runs inputs, corpus $(ls "$corpus" | wc -l) files"
    else
        echo "FAIL $h (log: $log)"
        grep -E 'ERROR|DISAGREEMENT|SUMMARY|Test unit written' "$log" | head -20
        return 1
    fi
}

status=0
pids=()
for h in "${harnesses[@]}"; do
    run_one "$h" &
    pids+=($!)
    if [ ${#pids[@]} -ge "$jobs" ]; then
        wait "${pids[0]}" || status=1
        pids=("${pids[@]:1}")
    fi
done
for p in "${pids[@]}"; do wait "$p" || status=1; done
[ $status = 0 ] && echo "fuzzing passed (${secs} s each)" || echo "fuzzing FAILED"
exit $status
