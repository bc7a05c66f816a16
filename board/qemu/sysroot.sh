#!/usr/bin/env bash
# Makes the arm64 sysroot of the emulated arm64 board from Debian packages only: apt resolves the
# dependency closure of board/qemu/arm64-packages.txt for arm64 as if nothing were installed (an
# empty dpkg status of its own), downloads the .debs into the cache and they are unpacked, not
# installed: the host's dpkg database and its amd64 packages are not touched. The tree serves
# twice: as CMAKE_SYSROOT of the cross build (cmake/aarch64-sysroot.cmake) and, over 9p, as the
# arm64 guest's root (its bash, python3, v4l2-ctl and the libraries facet's binaries load).
# Cache: ${XDG_CACHE_HOME:-$HOME/.cache}/facet/qemu/arm64-sysroot/
#   apt/, debs/   apt's own package cache and the downloaded .debs
#   uris.txt      the resolved closure (file names carry the versions); its hash stamps root/
#   root/         the unpacked tree, merged /usr (bin, sbin, lib link into usr/), absolute
#                 symlinks made relative so that they resolve inside the tree
# Rebuilt when the package list, this script or Debian's versions change. Needs arm64 in apt's
# lists (prep.sh --arch arm64 adds it). Prints the root on stdout.
# Usage: board/qemu/sysroot.sh [--help]
set -euo pipefail
source "$(dirname "$0")/lib.sh"

case "${1:-}" in
  --help | -h) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;;
  "") ;;
  *) die "unknown option '$1' (see --help)" ;;
esac
need_cmd apt-get apt
need_cmd dpkg-deb dpkg
need_cmd flock util-linux
list="$qemu_dir/arm64-packages.txt"
need_file "$list" "facet (board/qemu/arm64-packages.txt)"
s="$cache_root/arm64-sysroot"
mkdir -p "$s/apt/archives/partial" "$s/debs/partial" "$s/none/partial"
exec 8> "$cache_root/.sysroot-arm64.lock"
if ! flock -n 8; then
  progress "waiting for another run's sysroot.sh (lock $cache_root/.sysroot-arm64.lock)"
  flock 8
fi
: > "$s/empty-status"
mapfile -t pkgs < <(sed 's/#.*//;s/[[:space:]]//g;/^$/d' "$list")
apt_arm64=(apt-get -qq -o Debug::NoLocking=1 -o APT::Architecture=arm64 -o APT::Architectures::=arm64
  -o "Dir::State::status=$s/empty-status" -o "Dir::Cache=$s/apt" -o "Dir::Cache::archives=$s/debs"
  -o APT::Install-Recommends=0 -o APT::Install-Suggests=0 -o APT::Sandbox::User=root)
# The closure is resolved again only when the list, this script or apt's lists changed (about a
# minute of apt's work otherwise).
lists=$(apt-config shell d Dir::State::lists/d | sed "s/^d='\(.*\)'$/\1/")
rkey=$( { cat "$list" "$0"; find "${lists:-/var/lib/apt/lists}" -maxdepth 1 -type f -printf '%f %s %T@\n' | sort; } | sha256sum | cut -c1-16)
if [ "$(cat "$s/uris.key" 2>/dev/null)" != "$rkey" ] || [ ! -s "$s/uris.txt" ]; then
  progress "resolving ${#pkgs[@]} arm64 packages and their dependencies (apt)"
  # --print-uris lists only what the archive folder lacks: an empty one gives the whole closure.
  "${apt_arm64[@]}" -o "Dir::Cache::archives=$s/none" --print-uris install "${pkgs[@]}" > "$s/uris.new" 2> "$s/apt.err" ||
    die "apt cannot resolve the arm64 packages of $list: $(tail -n 3 "$s/apt.err") (arm64 in apt's lists? dpkg --add-architecture arm64 && apt-get update)"
  [ -s "$s/uris.new" ] || die "apt resolved no arm64 package ($s/apt.err)"
  mv "$s/uris.new" "$s/uris.txt"
  echo "$rkey" > "$s/uris.key"
fi
stamp="$(files_hash "$s/uris.txt" "$0")"
if [ "$(cat "$s/root/.stamp" 2>/dev/null)" = "$stamp" ]; then
  echo "$s/root"
  exit 0
fi

n=$(wc -l < "$s/uris.txt")
progress "downloading $n arm64 .debs ($(awk '{b += $3} END {printf "%.0f", b / 1e6}' "$s/uris.txt") MB in all; those in the cache are kept)"
DEBIAN_FRONTEND=noninteractive "${apt_arm64[@]}" -y --download-only install "${pkgs[@]}" > /dev/null 2> "$s/apt.err" ||
  die "apt-get --download-only of the arm64 packages failed: $(tail -n 3 "$s/apt.err")"
progress "unpacking $n arm64 packages into $s/root"
rm -rf "$s/root.new"
mkdir -p "$s/root.new/usr/bin" "$s/root.new/usr/sbin" "$s/root.new/usr/lib"
# Merged /usr, as a bookworm system has it: the packages' /bin, /sbin, /lib land in /usr.
ln -s usr/bin "$s/root.new/bin"
ln -s usr/sbin "$s/root.new/sbin"
ln -s usr/lib "$s/root.new/lib"
while read -r _ file _; do
  deb="$s/debs/$file"
  [ -f "$deb" ] || die "apt did not download $file"
  dpkg-deb --fsys-tarfile "$deb" | tar -x --keep-directory-symlink -C "$s/root.new" ||
    die "unpacking $file failed"
done < "$s/uris.txt"
# Absolute links (libfoo.so -> /lib/aarch64-linux-gnu/libfoo.so.1) would leave the tree when it
# is a sysroot: each becomes relative to its own folder.
find "$s/root.new" -type l -lname '/*' -print0 | while IFS= read -r -d '' l; do
  t=$(readlink "$l")
  ln -sfn "$(realpath -m -s --relative-to="$(dirname "$l")" "$s/root.new$t")" "$l"
done
# What the maintainer scripts' update-alternatives would link (they do not run on unpacking): the
# reference BLAS and LAPACK that armadillo, arpack and OpenCV load as libblas.so.3/liblapack.so.3.
for alt in blas lapack; do
  for f in "$s/root.new/usr/lib/aarch64-linux-gnu/$alt"/lib*.so*; do
    [ -e "$f" ] || continue
    l="$s/root.new/usr/lib/aarch64-linux-gnu/$(basename "$f")"
    [ -e "$l" ] || ln -s "$alt/$(basename "$f")" "$l"
  done
done
# The guest binds its kernel's modules here (board/qemu/init).
mkdir -p "$s/root.new/usr/lib/modules"
echo "$stamp" > "$s/root.new/.stamp"
rm -rf "$s/root"
mv "$s/root.new" "$s/root"
echo "$s/root"
