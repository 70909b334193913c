#!/usr/bin/env bash
# Prints the model crates built as FMUs, one per line: the root Cargo.toml's
# `[workspace.metadata.shoal] fmu-crates = [...]` (one line), the list the Makefile and
# scripts/light-build.sh read and shoal's registry of models (src/models.rs) is tested against.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
line="$(grep -E '^fmu-crates *= *\[' "$root/Cargo.toml")" \
  || { echo "fmu-crates.sh: $root/Cargo.toml has no one-line fmu-crates = [...]" >&2; exit 1; }
sed -e 's/^[^[]*\[//' -e 's/\].*$//' <<<"$line" | tr ',' '\n' | tr -d ' "' | grep -v '^$'
