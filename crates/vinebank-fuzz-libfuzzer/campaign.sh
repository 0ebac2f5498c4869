#!/usr/bin/env bash
# Rebuilds the fuzz targets' coverage corpus: the cache, outside git, that
# `cargo test -p vinebank-fuzz` replays and mutates when it is there.
#
#   crates/vinebank-fuzz-libfuzzer/campaign.sh [target...] [--runs N]
#
# For each target (every one when none is named): writes its seeds (made in
# code) into the cache, runs a libFuzzer campaign of N executions (default
# 10000000) from the cache and the kept regressions
# (crates/vinebank-fuzz/corpus/regressions/<target>/), then merges the cache
# (-merge=1) down to the smallest set with the same coverage.
#
# The cache: $VINEBANK_FUZZ_CORPUS/<target>/ (a relative path is taken from
# the workspace root), else crates/vinebank-fuzz/corpus/coverage/<target>/
# (.gitignored) -- the same folders the tests read.
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`). RUSTC_BOOTSTRAP=1 lets the
# stable compiler take cargo fuzz's -Z flags; `-s none` leaves out
# AddressSanitizer, which safe Rust does not need. A finding stops the
# script, with libFuzzer's reproducer in crates/vinebank-fuzz-libfuzzer/artifacts/<target>/.
set -euo pipefail

usage() {
    sed -n '5p' "${BASH_SOURCE[0]}" | sed 's/^#   //'
}

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$root"
fuzz_dir="$root/crates/vinebank-fuzz-libfuzzer"
regressions="$root/crates/vinebank-fuzz/corpus/regressions"

runs=10000000
targets=()
while (($# > 0)); do
    case "$1" in
        --runs)
            if (($# < 2)); then
                echo "campaign.sh: --runs needs a number" >&2
                exit 2
            fi
            runs="$2"
            shift 2
            ;;
        --runs=*)
            runs="${1#--runs=}"
            shift
            ;;
        -h | --help)
            usage
            exit 0
            ;;
        -*)
            echo "campaign.sh: unknown option $1" >&2
            usage >&2
            exit 2
            ;;
        *)
            targets+=("$1")
            shift
            ;;
    esac
done
if ! [[ "$runs" =~ ^[0-9]+$ ]]; then
    echo "campaign.sh: --runs takes a number of executions, not '$runs'" >&2
    exit 2
fi
if ! command -v cargo-fuzz > /dev/null; then
    echo "campaign.sh: needs cargo-fuzz (cargo install cargo-fuzz)" >&2
    exit 1
fi

# One cache folder for this script and the tests: an absolute path, passed on.
cache="${VINEBANK_FUZZ_CORPUS:-crates/vinebank-fuzz/corpus/coverage}"
case "$cache" in
    /*) ;;
    *) cache="$root/$cache" ;;
esac
export VINEBANK_FUZZ_CORPUS="$cache"

# The seeds into the cache; prints the targets it knows (an unknown one
# fails here), one a line.
written="$(cargo run -q -p vinebank-fuzz --example write_seeds -- ${targets[@]+"${targets[@]}"})"
mapfile -t targets <<< "$written"

for target in "${targets[@]}"; do
    if ! [[ "$target" =~ ^[a-z_]+$ ]]; then
        echo "campaign.sh: write_seeds named no target but '$target'" >&2
        exit 1
    fi
    out="$cache/$target"
    inputs=("$out")
    if [[ -d "$regressions/$target" ]]; then
        inputs+=("$regressions/$target")
    fi
    echo "== $target: $runs runs from ${inputs[*]}" >&2
    if ! RUSTC_BOOTSTRAP=1 cargo fuzz run --fuzz-dir "$fuzz_dir" -s none "$target" "${inputs[@]}" -- -runs="$runs"; then
        echo "campaign.sh: $target: a finding (reproducer in $fuzz_dir/artifacts/$target/): minimise it" \
            "(cargo fuzz tmin), fix it, and keep it in $regressions/$target/ named after what it broke" >&2
        exit 1
    fi
    # Merge into a fresh folder (only inputs that add coverage are kept),
    # then put it in the cache's place.
    merged="$cache/.$target.merging"
    rm -rf "$merged"
    mkdir -p "$merged"
    RUSTC_BOOTSTRAP=1 cargo fuzz run --fuzz-dir "$fuzz_dir" -s none "$target" "$merged" "$out" -- -merge=1
    rm -rf "$out"
    mv "$merged" "$out"
    echo "== $target: $(find "$out" -type f | wc -l) inputs kept in $out" >&2
done
