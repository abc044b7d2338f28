#!/usr/bin/env bash
# Coverage-guided fuzzing with cargo-fuzz (libFuzzer) of the readers and the whole pipeline.
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]
#
# Targets (fuzz/fuzz_targets/): step_parse (Part 21 parser), iges_parse (IGES records),
# iges_read (the IGES reader whole: entities, sewing, loops, topology check), step_read (parser + decoder +
# topology check), patch_read (patch JSON), mesh (read, mesh within a small budget, GLB).
# Default: 60 s each, all targets. Seeds: the project's fixtures and, when the checkout sits
# beside it, the corpus files of ../shared/step-corpus under 250 kB (60 kB for mesh; copied to a temporary
# directory, never into the project). What the fuzzer learns stays in fuzz/corpus/ (ignored
# by git). A crash lands in fuzz/artifacts/TARGET/; the script then prints it and exits 1:
# minimise it (cargo fuzz tmin), add it to tests/fuzz-cases/TARGET/ and fix the bug.
#
# The machine has one stable toolchain; cargo-fuzz needs nightly flags, which
# RUSTC_BOOTSTRAP=1 unlocks on stable.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(step_parse iges_parse iges_read step_read patch_read mesh)

command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked --version 0.13.2
export RUSTC_BOOTSTRAP=1
(cd fuzz && cargo fuzz build -O)

seeds_root="$(mktemp -d)"
trap 'rm -rf "$seeds_root"' EXIT
status=0
for t in "${targets[@]}"; do
    seeds="$seeds_root/$t"
    mkdir -p "$seeds" "fuzz/corpus/$t" "fuzz/artifacts/$t"
    case "$t" in
        patch_read) globs=(fixtures/*.json) ;;
        mesh) globs=(fixtures/*.json fixtures/*.step) ;;
        iges_parse | iges_read) globs=(fixtures/*.igs) ;;
        *) globs=(fixtures/*.step) ;;
    esac
    [ ${#globs[@]} -eq 0 ] || cp "${globs[@]}" "$seeds/"
    # The whole pipeline is slow on large files (seconds each under AddressSanitizer).
    limit=250k
    [ "$t" = mesh ] && limit=60k
    if [ "$t" = iges_parse ] || [ "$t" = iges_read ]; then
        # The shared IGES corpus' smaller files, else a hand-made record set.
        if [ -d ../shared/iges-corpus ]; then
            find ../shared/iges-corpus -name '*.igs' -size -250k -exec cp {} "$seeds/" \;
        fi
        printf '%-72sS%7d\n' "seed" 1 > "$seeds/minimal.igs"
    elif [ "$t" != patch_read ] && [ -d ../shared/step-corpus ]; then
        find ../shared/step-corpus -name '*.step' -size -"$limit" -exec cp {} "$seeds/" \;
    fi
    # Crashes, leaks, timeouts and out-of-memory inputs; not libFuzzer's slow-unit notes.
    findings() { find "fuzz/artifacts/$t" -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' \) | wc -l; }
    before=$(findings)
    echo "== $t: ${seconds} s"
    # -timeout: one input over 20 s is a hang; -rss_limit_mb: over 4 GB is a leak or blow-up.
    (cd fuzz && cargo fuzz run -O "$t" "corpus/$t" "$seeds" -- \
        -max_total_time="$seconds" -timeout=20 -rss_limit_mb=4096 -report_slow_units=60 \
        -print_final_stats=1 \
        2>&1 | grep -E "^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+==|SUMMARY|Test unit written)" || true)
    after=$(findings)
    if [ "$after" -gt "$before" ]; then
        echo "!! $t: new crash input(s) in fuzz/artifacts/$t/"
        ls -la "fuzz/artifacts/$t"
        status=1
    fi
done
exit $status
