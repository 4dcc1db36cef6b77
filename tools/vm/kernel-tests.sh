#!/usr/bin/env bash
# Runs the drivers' tests against a real Linux kernel, inside a qemu VM.
#
#   bash tools/vm/kernel-tests.sh [BUILD_DIR]      (default build/release)
#
# The development machines' kernel has no SocketCAN, no /dev/watchdog and no
# camera, so the unit tests reach the drivers through their seams. This
# script boots Debian 12's own kernel (linux-image-amd64) in qemu with a
# busybox initramfs holding BUILD_DIR/tests/kernel/test_kernel_drivers and
# the shared libraries it needs, loads vcan, can-raw, softdog (soft_noboot:
# an expiry is logged, not a reboot) and vivid (the kernel's virtual V4L2
# camera), brings up vcan0 with the CAN FD MTU and runs the tests there.
#
# The kernel and busybox packages are fetched from Debian's archive with
# `apt-get download` and unpacked into the cache (SB_VM_CACHE, default
# BUILD_DIR/vm-cache), never installed on the host. qemu-system-x86, kmod
# and cpio come from toolchain/debian-packages.txt (tools/setup-debian.sh).
# No KVM is needed (TCG emulation); the run takes a minute or two.
# Exit status: the test binary's, or 2 when the VM could not be run.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
build="$(cd "${1:-$here/build/release}" && pwd)"
cache="${SB_VM_CACHE:-$build/vm-cache}"
timeout_s="${SB_VM_TIMEOUT:-600}"
bin="$build/tests/kernel/test_kernel_drivers"
die() { echo "kernel-tests: $*" >&2; exit 2; }

[ -x "$bin" ] || die "$bin is not built (cmake --build $build --target test_kernel_drivers)"
for tool in qemu-system-x86_64 modinfo cpio apt-get dpkg-deb; do
  command -v "$tool" > /dev/null || die "$tool is missing: run tools/setup-debian.sh"
done

# --- Debian's kernel and busybox, unpacked into the cache ----------------
mkdir -p "$cache"
kpkg="$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')"
[ -n "$kpkg" ] || die "apt-cache knows no linux-image-amd64 (run apt-get update)"
kver="${kpkg#linux-image-}"
if [ ! -f "$cache/$kver/boot/vmlinuz-$kver" ]; then
  (cd "$cache" && rm -f ./*.deb && apt-get download "$kpkg" > /dev/null 2>&1) || die "cannot download $kpkg"
  rm -rf "$cache/$kver" && mkdir -p "$cache/$kver"
  dpkg-deb -x "$cache"/linux-image-*.deb "$cache/$kver"
  rm -f "$cache"/linux-image-*.deb
fi
if [ ! -x "$cache/busybox/bin/busybox" ]; then
  (cd "$cache" && rm -f ./busybox*.deb && apt-get download busybox-static > /dev/null 2>&1) || die "cannot download busybox-static"
  rm -rf "$cache/busybox" && mkdir -p "$cache/busybox"
  dpkg-deb -x "$cache"/busybox-static*.deb "$cache/busybox"
  rm -f "$cache"/busybox-static*.deb
fi
moddir="$cache/$kver/lib/modules/$kver"

# --- the initramfs ---------------------------------------------------------
root="$(mktemp -d)"
trap 'rm -rf "$root"' EXIT
mkdir -p "$root"/{bin,dev,proc,sys,tmp,run,tests,modules}
cp "$cache/busybox/bin/busybox" "$root/bin/busybox"

# Modules with their dependencies, in load order (dependencies first).
declare -A loaded=()
order=()
module_file() { # a module name as modinfo's depends writes it -> its .ko
  local pattern="${1//[-_]/[-_]}.ko"
  find "$moddir" -name "$pattern" -print -quit
}
visit() {
  local name="$1" file dep
  [ -n "${loaded[$name]:-}" ] && return 0
  loaded[$name]=1
  file="$(module_file "$name")"
  [ -n "$file" ] || die "module $name is not in $kpkg"
  for dep in $(modinfo -F depends "$file" | tr ',' ' '); do visit "$dep"; done
  cp "$file" "$root/modules/"
  order+=("$(basename "$file")")
}
for m in vcan can-raw softdog vivid; do visit "$m"; done
: > "$root/modules/load-order"
for f in "${order[@]}"; do
  opts=""
  [ "$f" = softdog.ko ] && opts="soft_noboot=1"
  echo "$f $opts" >> "$root/modules/load-order"
done

# The test binary and every shared library it loads, at the same paths.
cp "$bin" "$root/tests/"
ldd "$bin" | awk '/=> \// {print $3} /^\s*\/lib/ {print $1}' | sort -u | while read -r lib; do
  mkdir -p "$root$(dirname "$lib")"
  cp -L "$lib" "$root$lib"
done
# The dynamic loader, where the binary asks for it.
interp="$(readelf -l "$bin" | sed -n 's/.*Requesting program interpreter: \(.*\)]/\1/p')"
mkdir -p "$root$(dirname "$interp")"
cp -L "$interp" "$root$interp"

cat > "$root/init" <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mount -t tmpfs tmp /tmp
mount -t tmpfs run /run && mkdir -p /run/lock
while read -r mod opts; do
  insmod "/modules/$mod" $opts || echo "kernel-tests: insmod $mod failed"
done < /modules/load-order
ip link add dev vcan0 type vcan && ip link set dev vcan0 mtu 72 && ip link set dev vcan0 up \
  || echo "kernel-tests: vcan0 could not be set up"
echo "kernel-tests: kernel $(uname -r), devices: $(ls /dev/watchdog /dev/video0 2>&1 | tr '\n' ' ')"
cd /tests
./test_kernel_drivers --durations yes
echo "SUTUREBOX-KERNEL-TESTS-RC=$?"
poweroff -f
INIT
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) > "$root.cpio.gz"
trap 'rm -rf "$root" "$root.cpio.gz"' EXIT

# --- boot ------------------------------------------------------------------
log="$build/kernel-tests.log"
echo "kernel-tests: booting $kpkg in qemu (log: $log)"
set +e
timeout "$timeout_s" qemu-system-x86_64 -machine q35 -cpu max -smp 2 -m 1024 -nographic -no-reboot \
  -kernel "$cache/$kver/boot/vmlinuz-$kver" -initrd "$root.cpio.gz" \
  -append "console=ttyS0 panic=-1 quiet loglevel=3" < /dev/null > "$log" 2>&1
qrc=$?
set -e
tr -d '\r' < "$log" | grep -v '^\s*$' | sed -n '/kernel-tests:/,$p'
rc="$(tr -d '\r' < "$log" | sed -n 's/^SUTUREBOX-KERNEL-TESTS-RC=\([0-9]*\).*/\1/p' | tail -1)"
[ -n "$rc" ] || die "the VM did not report a result (qemu exit $qrc; see $log)"
exit "$rc"
