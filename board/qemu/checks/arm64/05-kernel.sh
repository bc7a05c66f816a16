#!/usr/bin/env bash
# The arm64 guest itself: Debian's arm64 kernel on qemu-system-aarch64 -M virt -cpu cortex-a72,
# and the facet binaries the other scripts run (10-v4l2, 40-hid: the amd64 scripts, linked here)
# are the cross-built aarch64 ones, in the sysroot's userland (its bash runs this).
. "$(dirname "$0")/lib.sh"
plan arm64-kernel arm64-binaries

kernel() {
  [ "$(uname -m)" = aarch64 ] || die "uname -m is $(uname -m)"
  grep -q "Debian" /proc/version || die "not Debian's kernel: $(cat /proc/version)"
  cat /proc/version
  grep -m1 -i "CPU part" /proc/cpuinfo
  # 0xd08: Cortex-A72 (qemu's -cpu cortex-a72)
  grep -qi "CPU part.*0xd08" /proc/cpuinfo || die "not a Cortex-A72: $(grep -m1 -i 'CPU part' /proc/cpuinfo)"
}

binaries() {
  local b
  [ "$(od -An -tx1 -j18 -N1 /bin/bash | tr -d ' ')" = b7 ] || die "/bin/bash is not aarch64: not the sysroot's userland"
  for b in facetd facet-hal-probe facet-hid-descriptor; do
    # e_machine at offset 18 of the ELF header: 0xb7 = EM_AARCH64.
    [ "$(od -An -tx1 -j18 -N1 "$bin/$b" | tr -d ' ')" = b7 ] || die "$bin/$b is not an aarch64 ELF file"
    echo "$b: aarch64"
  done
}

check arm64-kernel kernel
check arm64-binaries binaries
done_
