#!/usr/bin/env bash
# Fingerprints of what shoal produces: the sha256 of every scenario's results.csv and of the
# modelDescription.xml (and resources) of FMUs exported in several configurations. A refactor that
# promises bit-identical results runs this before and after and compares the two lists:
#   scripts/fingerprint.sh before.txt   (on the old commit, after `make build fmus`)
#   scripts/fingerprint.sh after.txt    (on the new one)
#   diff before.txt after.txt
# Uses target/release/shoal and target/fmu/release unless SHOAL_BIN / SHOAL_FMU_BINARIES say otherwise.
set -euo pipefail
out_list="$(realpath -m "${1:?usage: scripts/fingerprint.sh OUT.txt}")"
root="$(cd "$(dirname "$0")/.." && pwd)"
shoal="${SHOAL_BIN:-$root/target/release/shoal}"
bins="${SHOAL_FMU_BINARIES:-$root/target/fmu/release}"
work="$(mktemp -d "${TMPDIR:-/tmp}/shoal-fingerprint.XXXXXX")"
trap 'rm -rf "$work"' EXIT
cd "$root"

# Exported FMUs: the default, the planar and time-varying fields, a larger flock, a parameter default.
declare -A configs=(
  [default]=""
  [planar]="--dim 2 --field gaussian --agents 27 --sources 2"
  [time_varying]="--field time_varying --sources 1"
  [n100]="--agents 100"
  [set]="--set field:quadratic.centre[1]=2.5"
)
for name in $(printf '%s\n' "${!configs[@]}" | sort); do
  # shellcheck disable=SC2086
  "$shoal" export --out "$work/fmu-$name" --binaries "$bins" ${configs[$name]} >/dev/null
  for fmu in "$work/fmu-$name"/*.fmu; do
    mkdir -p "$work/x" && rm -rf "$work/x"/* && (cd "$work/x" && unzip -q "$fmu")
    (cd "$work/x" && find . -type f ! -path './binaries/*' | sort | while read -r f; do
      echo "export/$name/$(basename "$fmu")/${f#./} $(sha256sum "$f" | cut -d' ' -f1)"
    done)
  done
done >>"$work/list"

# Every shipped scenario, run in full on its own exported FMUs.
for scenario in examples/scenarios/*.toml; do
  name="$(basename "$scenario" .toml)"
  "$shoal" simulate "$scenario" --out "$work/run-$name" --binaries "$bins" --threads 2 --quiet --no-plots >/dev/null
  echo "simulate/$name/results.csv $(sha256sum "$work/run-$name/results.csv" | cut -d' ' -f1)"
done >>"$work/list"

sort "$work/list" >"$out_list"
echo "fingerprint: $(wc -l <"$out_list") files -> $out_list"
