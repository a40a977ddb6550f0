#!/usr/bin/env bash
# Builds the two wheels of lqc into OUTDIR:
#   lqc-<v>-cp39-abi3-manylinux_2_28_x86_64.whl      the Python package (abi3, CPython 3.9+)
#   lqc_cli-<v>-py3-none-manylinux_2_28_x86_64.whl   the `lqc` command (maturin `bin`)
# No container runs here, so both are cross-compiled against glibc 2.28 with zig
# (maturin --zig, the `ziglang` package from PyPI), then checked with `auditwheel show`:
# the script fails unless each is manylinux_2_28 or older.
#
#   bash packaging/build-wheels.sh OUTDIR
#
# Needs cargo and python3 (3.9+); maturin, ziglang and auditwheel are installed into a
# build venv (OUTDIR/.build-venv, reused) from PyPI. CARGO_TARGET_DIR defaults to
# target/wheels so the zig-linked build does not invalidate the ordinary one.
set -euo pipefail
# shellcheck source=packaging/outdir.sh
source "$(dirname "$0")/outdir.sh" "bash packaging/build-wheels.sh OUTDIR" "$@"
compat="manylinux_2_28"

venv="$out/.build-venv"
if [ ! -x "$venv/bin/maturin" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --upgrade pip
  "$venv/bin/pip" install --quiet "maturin>=1.5,<2" "ziglang" "auditwheel>=6"
fi
export PATH="$venv/bin:$PATH"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target/wheels}"

build() {
  maturin build --release --locked --zig --compatibility "$compat" \
    --manifest-path "$1" --out "$out" --interpreter python3
}
echo "== the Python package (abi3)"
build "$root/crates/lqc-py/Cargo.toml"
echo "== the lqc command (bin)"
build "$root/crates/lqc-cli/Cargo.toml"

echo "== auditwheel: each wheel is $compat or older"
status=0
for wheel in "$out"/lqc-*.whl "$out"/lqc_cli-*.whl; do
  report="$(auditwheel show "$wheel")"
  echo "$report"
  # "is consistent with the following platform tag: "manylinux_2_X_x86_64"": X <= 28.
  tag="$(printf '%s\n' "$report" | grep -o 'manylinux_2_[0-9]*' | head -1)"
  minor="${tag#manylinux_2_}"
  if [ -z "$tag" ] || [ "$minor" -gt 28 ]; then
    echo "error: $(basename "$wheel") is not manylinux_2_28 or older (auditwheel: ${tag:-no tag})" >&2
    status=1
  fi
done
exit $status
