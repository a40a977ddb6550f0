# Sourced by the build scripts that write into one output folder (packaging/build-wheels.sh,
# docs/build.sh): checks that exactly one argument, OUTDIR, was given (else prints the
# script's usage line and exits 2), creates it, and sets `root` (the repository) and `out`
# (OUTDIR as an absolute path).
#   source "$(dirname "$0")/../packaging/outdir.sh" "bash docs/build.sh OUTDIR" "$@"
usage="$1"
shift
if [ $# -ne 1 ]; then
  echo "usage: $usage" >&2
  exit 2
fi
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mkdir -p "$1"
out="$(cd "$1" && pwd)"
