#!/usr/bin/env bash
# Runs every command of README.md in order, as a new user would on a fresh clone: the
# two commands, then each example of "More", in a scratch folder holding simulated
# stand-ins for the files the examples name (dev/examples/readme_fixtures.rs) and links
# to the bundled scans/ and scripts/. Any command that fails stops the run with its
# output. Then every subcommand's --help is read for words a user cannot follow.
#
# Usage: scripts/readme_commands.sh
#   README_SKIP_TESTS=1 skips `cargo test --release` (CI has just run it).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$root"
cargo build --release --quiet --bin trunkline
cargo build --release --quiet -p trunkline-dev --example readme_fixtures
target/release/examples/readme_fixtures "$work"
ln -s "$root/scans" "$work/scans"
ln -s "$root/scripts" "$work/scripts"
export PATH="$root/target/release:$PATH"

# The indented command lines of the sections "The two commands" and "More".
mapfile -t commands < <(awk '
    /^## / { section = $0 }
    section ~ /^## (The two commands|More)$/ && /^    [a-z]/ { sub(/^    /, ""); print }
' README.md)
if [ "${#commands[@]}" -lt 20 ]; then
    echo "readme_commands: found only ${#commands[@]} commands in README.md" >&2
    exit 1
fi
k=0
for c in "${commands[@]}"; do
    k=$((k + 1))
    dir="$work"
    case "$c" in
        "cargo test"*)
            if [ -n "${README_SKIP_TESTS:-}" ]; then
                echo "[$k] skipped (run just before): $c"
                continue
            fi
            dir="$root" ;;
        cargo*) dir="$root" ;;
    esac
    echo "[$k] $c"
    if ! (cd "$dir" && bash -euo pipefail -c "$c") >"$work/.out" 2>&1; then
        echo "readme_commands: FAILED: $c" >&2
        tail -n 40 "$work/.out" >&2
        exit 1
    fi
    tail -n 2 "$work/.out" | cut -c1-160 | sed 's/^/      /'
done

# Help text cites papers by author and title: no section signs, file or issue numbers.
for sub in "" $(trunkline --help | awk '/^Commands:/{on=1; next} on && /^  [a-z]/{print $1}' | grep -v '^help$'); do
    text="$(trunkline $sub --help)"
    if grep -nE '§|paper 00[0-9]|papers? [0-9]{3}|issue[- ]?[0-9]' <<<"$text"; then
        echo "readme_commands: \`trunkline $sub --help\` cites papers by number or section" >&2
        exit 1
    fi
done
echo "readme_commands: ${#commands[@]} README commands and every --help ok"
