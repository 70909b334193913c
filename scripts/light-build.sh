#!/usr/bin/env bash
# Proves that `shoal export` and `shoal check` build from Rust alone (issue 12 item 6):
#  1. the crate graph of `--no-default-features` has no crate that needs libclang (bindgen,
#     clang-sys, fmi-sys), OpenBLAS (clarabel, openblas-src/-build and its TLS download stack)
#     or fontconfig (font-kit, yeslogic-fontconfig-sys, plotters);
#  2. that build succeeds with those libraries hidden: LIBCLANG_PATH pointing nowhere,
#     PKG_CONFIG_PATH/LIBRARY_PATH emptied and, where a mount namespace can be had (root), every
#     libclang, OpenBLAS/BLAS/LAPACK/gfortran and fontconfig library and .pc file masked by an
#     empty file for the build's processes only;
#  3. the binary links none of them, exports and checks FMUs (the check's run skipped, saying
#     why), and names the feature a left-out command needs.
# Run by `make test` (target test-light) after `make fmus`; it builds into target/light, so a
# second run is incremental and target/release/shoal (the full build) is left alone.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
cargo="${CARGO:-cargo}"
bins="${SHOAL_FMU_BINARIES:-$root/target/fmu/release}"
target="$root/target/light"
fail() { echo "light-build: FAIL: $*" >&2; exit 1; }

# 1. The crate graph.
forbidden='^(bindgen|clang-sys|fmi-sys|fmi|clarabel|openblas-src|openblas-build|blas-src|lapack-src|ureq|rustls|aws-lc-sys|aws-lc-rs|font-kit|yeslogic-fontconfig-sys|servo-fontconfig-sys|plotters|lpv-synth) '
graph="$("$cargo" tree -p shoal --no-default-features -e normal,build --prefix none)"
if bad="$(grep -E "$forbidden" <<<"$graph" | sort -u)"; then
  fail "the --no-default-features graph still has: $(tr '\n' ' ' <<<"$bad")"
fi
echo "light-build: crate graph of --no-default-features: $(sort -u <<<"$graph" | wc -l) crates, none needing libclang, OpenBLAS or fontconfig"

# 2. The build with the libraries hidden.
build=("$cargo" build --release -p shoal --no-default-features --target-dir "$target")
hide_env=(env LIBCLANG_PATH=/nonexistent PKG_CONFIG_PATH= PKG_CONFIG_LIBDIR=/nonexistent
  LIBRARY_PATH= OPENBLAS_DIR=/nonexistent)
masked=()
while IFS= read -r f; do masked+=("$f"); done < <(
  ls -d /usr/lib/llvm-*/lib/libclang*.so* /usr/lib/*-linux-gnu/libclang*.so* \
    /usr/lib/*-linux-gnu/libopenblas*.so* /usr/lib/*-linux-gnu/openblas*/*.so* \
    /usr/lib/*-linux-gnu/libblas*.so* /usr/lib/*-linux-gnu/liblapack*.so* \
    /usr/lib/*-linux-gnu/libgfortran*.so* /usr/lib/*-linux-gnu/libfontconfig*.so* \
    /usr/lib/*-linux-gnu/pkgconfig/{fontconfig,openblas*,blas*,lapack*}.pc 2>/dev/null || true)
if [ "$(id -u)" = 0 ] && unshare -m true 2>/dev/null && [ ${#masked[@]} -gt 0 ]; then
  # In a private mount namespace: each file is covered by /dev/null (size 0), then the build.
  # shellcheck disable=SC2016
  unshare -m bash -euo pipefail -c '
    n=$1; shift
    for f in "${@:1:$n}"; do mount --bind /dev/null "$f"; done
    for f in "${@:1:$n}"; do [ ! -s "$f" ] || { echo "light-build: $f is still visible" >&2; exit 1; }; done
    shift "$n"
    exec "$@"' mask "${#masked[@]}" "${masked[@]}" "${hide_env[@]}" "${build[@]}" \
    || fail "the --no-default-features build failed with the libraries hidden"
  echo "light-build: built with ${#masked[@]} library and .pc files of libclang, OpenBLAS, BLAS/LAPACK, gfortran and fontconfig masked"
else
  "${hide_env[@]}" "${build[@]}" || fail "the --no-default-features build failed"
  echo "light-build: built with LIBCLANG_PATH/PKG_CONFIG_PATH/LIBRARY_PATH hidden (no mount namespace here: library files not masked)"
fi
light="$target/release/shoal"

# 3. What it links and what it does.
needed="$(readelf -d "$light" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p' | tr '\n' ' ')"
if grep -Eq 'clang|openblas|blas|lapack|gfortran|fontconfig|freetype' <<<"$needed"; then
  fail "the binary links $needed"
fi
echo "light-build: the binary links only: $needed"
work="$(mktemp -d "${TMPDIR:-/tmp}/shoal-light.XXXXXX")"
trap 'rm -rf "$work"' EXIT
"$light" export --out "$work/fmu" --agents 3 --binaries "$bins" >/dev/null
"$light" export --out "$work/fmu/fmu3" --agents 3 --fmi 3 --binaries "$bins" >/dev/null
# Every FMU the export wrote (as many as the registry of models has, in each standard).
exported=("$work"/fmu/*.fmu "$work"/fmu/fmu3/*.fmu)
[ "${#exported[@]}" -eq "$((2 * $(scripts/fmu-crates.sh | wc -l)))" ] \
  || fail "the export wrote ${#exported[@]} FMUs, not two for each of: $(scripts/fmu-crates.sh | tr '\n' ' ')"
for fmu in "${exported[@]}"; do
  out="$("$light" check "$fmu")" || fail "check of $fmu: $out"
  grep -q "no problems found" <<<"$out" || fail "check of $fmu: $out"
  grep -q "the short run (instantiate, 10 steps) was skipped" <<<"$out" \
    || fail "check of $fmu does not say that the run was skipped: $out"
done
printf 'not an fmu' >"$work/bad.fmu"
if "$light" check "$work/bad.fmu" 2>"$work/err"; then fail "check passed a file that is not an FMU"; fi
grep -q "not a zip archive" "$work/err" || fail "check of a non-FMU: $(cat "$work/err")"
set +e
"$light" simulate examples/scenarios/helix.toml --out "$work/run" 2>"$work/err"
rc=$?
set -e
[ "$rc" = 2 ] && grep -q "needs the \`simulate\` feature" "$work/err" \
  || fail "simulate in the light build: exit $rc, $(cat "$work/err")"
echo "light-build: export and check work (3 FMI 2.0 and 3 FMI 3.0 FMUs checked, run skipped as stated); simulate names its feature"
echo "light-build: 1 passed, 0 failed"
