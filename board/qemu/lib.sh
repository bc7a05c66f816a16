# Shared by the emulated board's host-side scripts (sourced, not run). Defines the cache layout,
# the kernel ABI lookup and the error/progress helpers. Callers set `set -euo pipefail` first.

qemu_dir=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo_root=$(cd "$qemu_dir/../.." && pwd)
cache_root="${XDG_CACHE_HOME:-$HOME/.cache}/facet/qemu"

die() {
  echo "qemu: error: $*" >&2
  exit 2
}

# Progress on stderr with the seconds since the outermost script started (prep.sh run by
# run-tests.sh counts on from it), so that stdout stays the results.
: "${FACET_QEMU_T0:=$(date +%s)}"
export FACET_QEMU_T0
progress() {
  printf 'qemu: [%3ds] %s\n' "$(($(date +%s) - FACET_QEMU_T0))" "$*" >&2
}

# Debian architecture name <-> kernel flavour and qemu binary.
arch_check() {
  case "$1" in
    amd64 | arm64) ;;
    *) die "unknown architecture '$1' (amd64 or arm64)" ;;
  esac
}

# The ABI of the kernel Debian currently ships for an architecture (e.g. 6.1.0-59), from the
# linux-image-<flavour> metapackage's dependency. Needs the apt lists of that architecture.
kernel_abi() {
  local arch=$1 spec abi
  spec="linux-image-$arch"
  [ "$arch" = amd64 ] || spec="linux-image-$arch:$arch"
  abi=$(apt-cache depends "$spec" 2>/dev/null | sed -n "s/.*Depends: linux-image-\(.*\)-$arch\(:$arch\)\?\$/\1/p" | head -n1)
  [ -n "$abi" ] || die "apt-cache knows no $spec (run apt-get update$([ "$arch" = amd64 ] || echo "; arm64 needs dpkg --add-architecture arm64"))"
  echo "$abi"
}

# Fails naming the package when a command or file is missing.
need_cmd() {
  command -v "$1" >/dev/null 2>&1 || die "'$1' not found: install Debian package $2"
}
need_file() {
  [ -e "$1" ] || die "$1 not found: install Debian package $2"
}

# Installs Debian packages that are missing (root or sudo), naming them.
apt_install() {
  local missing=() p sudo=""
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  progress "installing ${missing[*]}"
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null ||
    die "apt-get install ${missing[*]} failed"
}

# sha256 of the files that decide a build's output, for cache stamps.
files_hash() {
  cat "$@" | sha256sum | cut -c1-16
}
