#!/usr/bin/env bash
# Prepares the emulated board's kernel and initramfs from Debian packages only, cached under
# ${XDG_CACHE_HOME:-$HOME/.cache}/facet/qemu/<arch>-<abi>/:
#   deb/          linux-image-<abi>-<arch>.deb (apt-get download; the kernel is not installed)
#   kroot/        the .deb unpacked, plus the out-of-tree modules (amd64: vimc, vkms, dummy_hcd
#                 with isochronous endpoints), depmod'ed
#   src/, kmod/   the driver sources extracted from linux-source-6.1 and v4l2loopback-source, and
#                 their builds (amd64)
#   initrd.gz     busybox, board/qemu/init and the module closure; rebuilt on every run
# The ABI is the one Debian ships now (apt-cache), so a new kernel point release is picked up and
# rebuilt. Prints the prepared folder on stdout. Runs one at a time per architecture (a lock in
# the cache), so that concurrent runs (two clones) never see a half-built tree.
# Usage: board/qemu/prep.sh [--arch amd64|arm64] [--into DIR]
#   --into DIR   also copy vmlinuz, initrd.gz and abi into DIR (a run's own folder), under the
#                lock: a later prep by another run cannot change what this run boots
set -euo pipefail
source "$(dirname "$0")/lib.sh"

usage() {
  sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"
}

arch=amd64
into=""
while [ $# -gt 0 ]; do
  case "$1" in
    --help | -h) usage; exit 0 ;;
    --arch) [ $# -ge 2 ] || die "--arch needs a value"; arch=$2; shift ;;
    --into) [ $# -ge 2 ] || die "--into needs a value"; into=$2; shift ;;
    *) die "unknown option '$1' (see --help)" ;;
  esac
  shift
done
arch_check "$arch"
[ -z "$into" ] || [ -d "$into" ] || die "--into $into: no such folder"
need_cmd flock util-linux
mkdir -p "$cache_root"
exec 9> "$cache_root/.prep-$arch.lock"
if ! flock -n 9; then
  progress "waiting for another run's prep.sh --arch $arch (lock $cache_root/.prep-$arch.lock)"
  flock 9
fi

# Modules the checks load, with everything they depend on (the closure is computed below).
modules=(virtio_pci virtio_console 9pnet_virtio 9p configfs vivid dummy_hcd libcomposite usb_f_hid
  usb_f_ncm usb_f_fs usbhid hid-generic cdc_ncm)
# Built here (amd64 only): from linux-source-6.1, and v4l2loopback from v4l2loopback-source.
oot_names=(vimc vkms dummy_hcd v4l2loopback)
if [ "$arch" = amd64 ]; then
  modules+=(vimc vkms bochs usb_f_uvc uvcvideo v4l2loopback)
fi

need_cmd apt-get apt
need_cmd dpkg-deb dpkg
need_cmd depmod kmod
need_cmd cpio cpio
need_cmd gzip gzip
if [ "$arch" != amd64 ] && ! dpkg --print-foreign-architectures | grep -qx "$arch"; then
  # A lasting change to the host's apt set-up, made only for a foreign-architecture guest.
  [ "$(id -u)" -eq 0 ] || die "apt does not know $arch packages: run dpkg --add-architecture $arch && apt-get update"
  progress "adding the $arch architecture to dpkg (dpkg --add-architecture $arch; apt-get update)"
  dpkg --add-architecture "$arch"
  apt-get update -qq || die "apt-get update failed after dpkg --add-architecture $arch"
fi
abi=$(kernel_abi "$arch")
kver="$abi-$arch"
cache="$cache_root/$arch-$abi"
mkdir -p "$cache/deb"

# --- kernel package ---
deb=$(ls "$cache/deb"/linux-image-"$kver"_*.deb 2>/dev/null | head -n1 || true)
if [ -z "$deb" ]; then
  progress "downloading linux-image-$kver"
  spec="linux-image-$kver"
  [ "$arch" = amd64 ] || spec="$spec:$arch"
  (cd "$cache/deb" && apt-get download -qq -o APT::Sandbox::User=root "$spec" >/dev/null 2>&1) ||
    die "apt-get download $spec failed"
  deb=$(ls "$cache/deb"/linux-image-"$kver"_*.deb | head -n1)
fi
busybox=/bin/busybox
if [ "$arch" != amd64 ]; then
  bb=$(ls "$cache/deb"/busybox-static_*_"$arch".deb 2>/dev/null | head -n1 || true)
  if [ -z "$bb" ]; then
    progress "downloading busybox-static:$arch"
    (cd "$cache/deb" && apt-get download -qq -o APT::Sandbox::User=root "busybox-static:$arch" >/dev/null 2>&1) ||
      die "apt-get download busybox-static:$arch failed"
    bb=$(ls "$cache/deb"/busybox-static_*_"$arch".deb | head -n1)
  fi
  if [ ! -x "$cache/busybox/bin/busybox" ]; then
    rm -rf "$cache/busybox"
    dpkg-deb -x "$bb" "$cache/busybox"
  fi
  busybox="$cache/busybox/bin/busybox"
else
  need_file /bin/busybox busybox-static
  file -L /bin/busybox 2>/dev/null | grep -q 'statically linked' || die "/bin/busybox is not static: install busybox-static"
fi

# --- out-of-tree modules (amd64) ---
stamp_inputs=("$qemu_dir/prep.sh")
if [ "$arch" = amd64 ]; then
  stamp_inputs+=("$qemu_dir/dummy_hcd-isoc.diff")
  need_cmd make make
  need_cmd gcc gcc
  need_cmd patch patch
  need_cmd xz xz-utils
  need_file /usr/src/linux-source-6.1.tar.xz linux-source-6.1
  need_file /usr/src/v4l2loopback.tar.bz2 v4l2loopback-source
  headers=/usr/src/linux-headers-$kver
  [ -d "$headers" ] || apt_install "linux-headers-$kver"
  need_file "$headers/Makefile" "linux-headers-$kver"
fi
stamp="$abi $(files_hash "${stamp_inputs[@]}")"

if [ "$arch" = amd64 ]; then
  src="$cache/src"
  srcver=$(dpkg-query -W -f='${Version}' linux-source-6.1)
  if [ "$(cat "$src/.version" 2>/dev/null)" != "$srcver" ]; then
    progress "extracting vimc, vkms, dummy_hcd from linux-source-6.1 $srcver (about a minute)"
    rm -rf "$src" && mkdir -p "$src"
    tar -xJf /usr/src/linux-source-6.1.tar.xz -C "$src" --strip-components=1 \
      linux-source-6.1/drivers/media/test-drivers/vimc linux-source-6.1/drivers/gpu/drm/vkms \
      linux-source-6.1/drivers/usb/gadget/udc/dummy_hcd.c
    echo "$srcver" > "$src/.version"
  fi
  imgver=$(dpkg-deb -f "$deb" Version)
  [ "${srcver%%-*}" = "${imgver%%-*}" ] ||
    progress "note: linux-source-6.1 is $srcver, the kernel $imgver (same ABI $abi: modules load)"
  lbver=$(dpkg-query -W -f='${Version}' v4l2loopback-source)
  kmod="$cache/kmod"
  if [ "$(cat "$kmod/.stamp" 2>/dev/null)" != "$stamp $srcver $lbver" ]; then
    rm -rf "$kmod" && mkdir -p "$kmod"
    cp -r "$src/drivers/media/test-drivers/vimc" "$kmod/vimc"
    cp -r "$src/drivers/gpu/drm/vkms" "$kmod/vkms"
    mkdir "$kmod/dummy_hcd"
    cp "$src/drivers/usb/gadget/udc/dummy_hcd.c" "$kmod/dummy_hcd/"
    # -p5: the patch names the file by its path in the kernel tree (a/drivers/usb/gadget/udc/).
    patch -s -p5 -d "$kmod/dummy_hcd" < "$qemu_dir/dummy_hcd-isoc.diff" ||
      die "board/qemu/dummy_hcd-isoc.diff does not apply to linux-source-6.1 $srcver"
    echo 'obj-m += dummy_hcd.o' > "$kmod/dummy_hcd/Kbuild"
    # Debian's tarball holds modules/v4l2loopback/ (its Makefile sets obj-m for kbuild).
    mkdir "$kmod/v4l2loopback"
    tar -xjf /usr/src/v4l2loopback.tar.bz2 -C "$kmod/v4l2loopback" --strip-components=2 \
      modules/v4l2loopback/v4l2loopback.c modules/v4l2loopback/v4l2loopback_formats.h modules/v4l2loopback/Makefile
    for m in "${oot_names[@]}"; do
      progress "building $m.ko against linux-headers-$kver"
      make -s -C "$headers" M="$kmod/$m" CONFIG_VIDEO_VIMC=m CONFIG_DRM_VKMS=m \
        -j"${FACET_JOBS:-$(nproc)}" modules > "$kmod/$m.log" 2>&1 ||
        { tail -n 20 "$kmod/$m.log" >&2; die "building $m.ko failed (log: $kmod/$m.log)"; }
      [ -f "$kmod/$m/$m.ko" ] || die "building $m.ko produced no module (log: $kmod/$m.log)"
    done
    echo "$stamp $srcver $lbver" > "$kmod/.stamp"
  fi
fi

# --- the unpacked kernel with the out-of-tree modules in place ---
kroot="$cache/kroot"
kstamp="$stamp $(basename "$deb") $(cat "$cache/kmod/.stamp" 2>/dev/null || true)"  # rebuilt modules: unpack again
if [ "$(cat "$kroot/.stamp" 2>/dev/null)" != "$kstamp" ]; then
  progress "unpacking $(basename "$deb")"
  rm -rf "$kroot"
  dpkg-deb -x "$deb" "$kroot"
  mdir="$kroot/lib/modules/$kver"
  [ -d "$mdir" ] || die "$(basename "$deb") has no lib/modules/$kver"
  if [ "$arch" = amd64 ]; then
    mkdir -p "$mdir/extra"
    cp "$kmod/vimc/vimc.ko" "$kmod/vkms/vkms.ko" "$kmod/v4l2loopback/v4l2loopback.ko" "$mdir/extra/"
    # Replaces Debian's dummy_hcd: depmod -b prefers kernel/ over an updates/ copy here.
    stock=$(find "$mdir/kernel/drivers/usb/gadget/udc" -name 'dummy_hcd.ko*')
    [ -n "$stock" ] || die "$(basename "$deb") has no dummy_hcd module"
    rm -f "$stock"
    cp "$kmod/dummy_hcd/dummy_hcd.ko" "$mdir/kernel/drivers/usb/gadget/udc/dummy_hcd.ko"
  fi
  depmod -b "$kroot" "$kver"
  echo "$kstamp" > "$kroot/.stamp"
fi
vmlinuz="$kroot/boot/vmlinuz-$kver"
[ -f "$vmlinuz" ] || die "$(basename "$deb") has no boot/vmlinuz-$kver"

# --- initramfs ---
r="$cache/initrd.root"
rm -rf "$r"
mkdir -p "$r"/{bin,sbin,proc,sys,dev,tmp,mnt,lib/modules/"$kver"}
cp "$busybox" "$r/bin/busybox"
# Every applet (the host's busybox-static lists them; the same Debian version on each arch).
for a in $(/bin/busybox --list); do
  [ "$a" = busybox ] || ln -s busybox "$r/bin/$a"
done
ln -s ../bin/busybox "$r/sbin/modprobe"  # the kernel's request_module runs /sbin/modprobe
cp "$qemu_dir/init" "$r/init"
chmod +x "$r/init"
for m in "${modules[@]}"; do
  out=$(modprobe -d "$kroot" -S "$kver" --show-depends "$m" 2>&1) || die "module $m: $out"
  echo "$out"
done | awk '$1 == "insmod" { print $2 }' | sort -u | while read -r ko; do
  rel=${ko#"$kroot"/}
  mkdir -p "$r/$(dirname "$rel")"
  cp "$ko" "$r/$rel"
done
cp "$kroot/lib/modules/$kver"/modules.{order,builtin,builtin.modinfo} "$r/lib/modules/$kver/"
find "$r/lib/modules" -name '*.ko' -exec strip --strip-debug {} + 2>/dev/null || true
depmod -b "$r" "$kver"
(cd "$r" && find . | cpio -o -H newc --quiet | gzip -1) > "$cache/initrd.gz"
ln -sf "$vmlinuz" "$cache/vmlinuz"
echo "$abi" > "$cache/abi"
if [ -n "$into" ]; then
  cp "$vmlinuz" "$into/vmlinuz"
  cp "$cache/initrd.gz" "$cache/abi" "$into/"
fi
echo "$cache"
