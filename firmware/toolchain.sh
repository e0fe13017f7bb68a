#!/usr/bin/env bash
# Build SDCC 4.2.0 with only the pic14 port, plus its pic14 libsdcc, into
# firmware/.toolchain/ (git-ignored). Idempotent: a finished build is reused.
#
# Why from source: Debian's sdcc package is built without the PIC ports
# ("error 131: cannot generate code for target 'pic14'").
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
tc="$here/.toolchain"
prefix="$tc/sdcc"
stamp="$tc/.done-sdcc-4.2.0-pic14"

if [[ -f "$stamp" && -x "$prefix/bin/sdcc" && -f "$prefix/lib/pic14/libsdcc.lib" ]]; then
    echo "toolchain: SDCC pic14 already built in $prefix"
    exit 0
fi

export DEBIAN_FRONTEND=noninteractive
SUDO=""
if [[ "$(id -u)" -ne 0 ]]; then SUDO="sudo"; fi
need_install=()
for tool in gpasm:gputils gplink:gputils gpsim:gpsim bison:bison flex:flex gcc:gcc g++:g++ make:make dpkg-source:dpkg-dev; do
    command -v "${tool%%:*}" >/dev/null || need_install+=("${tool##*:}")
done
[[ -f /usr/include/boost/version.hpp ]] || need_install+=(libboost-dev)
[[ -f /usr/include/zlib.h ]] || need_install+=(zlib1g-dev)
if ((${#need_install[@]})); then
    if [[ -n "$SUDO" ]] && ! command -v sudo >/dev/null; then
        echo "toolchain: missing ${need_install[*]} and there is no sudo: install them as root" >&2
        exit 1
    fi
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_install[@]}"
fi

mkdir -p "$tc"
cd "$tc"
src="$(ls -d sdcc-[0-9]*/ 2>/dev/null | head -n1 || true)"; src="${src%/}"
if [[ -z "$src" || ! -f "$src/configure" ]]; then
    # The source package comes through apt with a private source list and state under
    # .toolchain/apt: the machine's own deb entries for this release (its URIs and suites,
    # whatever mirror it uses) as deb-src. Needs no root and changes nothing on the system.
    codename="$(. /etc/os-release && echo "${VERSION_CODENAME:-}")"
    apt_dir="$tc/apt"
    rm -rf "$apt_dir"
    mkdir -p "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial" "$apt_dir/sources"
    if compgen -G "/etc/apt/sources.list.d/*.sources" >/dev/null; then
        awk -v rel="$codename" '
            BEGIN { RS = ""; ORS = "\n\n" }
            /(^|\n)Types:[^\n]*deb/ && /(^|\n)Suites:[^\n]*/ && !/(^|\n)Enabled: *no/ {
                n = split($0, lines, "\n"); keep = 0; out = ""
                for (i = 1; i <= n; i++) {
                    if (lines[i] ~ /^Types:/) lines[i] = "Types: deb-src"
                    if (lines[i] ~ /^Suites:/ && (rel == "" || index(lines[i] " ", " " rel " ") || index(lines[i], " " rel "-"))) keep = 1
                    if (lines[i] !~ /^#/) out = out lines[i] "\n"
                }
                if (keep) printf "%s\n", out
            }' /etc/apt/sources.list.d/*.sources >"$apt_dir/sources/machine.sources"
    fi
    if [[ -f /etc/apt/sources.list ]]; then
        { grep -E '^deb[[:space:]]' /etc/apt/sources.list | grep -w -- "${codename:-.}" |
            sed 's/^deb[[:space:]]/deb-src /'; } >"$apt_dir/sources/machine.list" || true
    fi
    apt_opts=(-o Dir::Etc::sourcelist=/dev/null -o "Dir::Etc::sourceparts=$apt_dir/sources"
              -o "Dir::State::Lists=$apt_dir/lists" -o "Dir::Cache=$apt_dir/cache" -o Debug::NoLocking=1)
    echo "toolchain: fetching the sdcc source package (deb-src of this machine's apt sources)"
    apt-get "${apt_opts[@]}" update -qq
    apt-get "${apt_opts[@]}" source -qq sdcc=4.2.0+dfsg-1 || apt-get "${apt_opts[@]}" source -qq sdcc
    src="$(ls -d sdcc-[0-9]*/ 2>/dev/null | head -n1)"; src="${src%/}"
fi
[[ -d "$src" ]] || { echo "toolchain: sdcc source not found in $tc" >&2; exit 1; }

cd "$src"
jobs="$(nproc 2>/dev/null || echo 2)"
if [[ ! -x "$prefix/bin/sdcc" ]]; then
    disable=()
    for port in mcs51 z80 z180 r2k r2ka r3ka sm83 tlcs90 ez80_z80 z80n ds390 ds400 pic16 hc08 s08 stm8 \
                pdk13 pdk14 pdk15 pdk16 mos6502 mos65c02; do
        disable+=("--disable-$port-port")
    done
    ./configure --prefix="$prefix" --enable-pic14-port --disable-non-free --disable-ucsim \
        --disable-sdcdb --disable-device-lib --disable-packihx \
        "${disable[@]}" >"$tc/configure.log" 2>&1 || { tail -n 30 "$tc/configure.log" >&2; exit 1; }
    make -j"$jobs" >"$tc/make.log" 2>&1 || { tail -n 40 "$tc/make.log" >&2; exit 1; }
    make install >"$tc/install.log" 2>&1 || { tail -n 30 "$tc/install.log" >&2; exit 1; }
fi

# libsdcc for pic14 (integer multiply/divide helpers, generic pointers) from the
# free sources; the file list is the one in device/lib/pic14/Makefile.common.
dev="$tc/$src/device"
p14="$dev/lib/pic14"
libout="$tc/libsdcc-build"
rm -rf "$libout" "$tc/libsdcc.log"
mkdir -p "$libout"
cd "$libout"
objs=()
sources=()
for name in $(sed -n 's/^LIBSDCC_SOURCES_COMMON += \.\.\///p' "$p14/Makefile.common"); do
    if [[ -f "$p14/libsdcc/$name" ]]; then sources+=("$p14/libsdcc/$name"); else sources+=("$dev/lib/$name"); fi
done
sources+=("$p14/libsdcc/regular/shadowregs.c" "$p14"/libsdcc/regular/*.S)
for f in "${sources[@]}"; do
    o="$(basename "${f%.*}").o"
    if [[ "$f" == *.c ]]; then
        "$prefix/bin/sdcc" -mpic14 -p16f877a -c --std-c11 --less-pedantic --no-warn-non-free \
            -I"$dev/include/pic14" -I"$dev/include" -o "$o" "$f" >>"$tc/libsdcc.log" 2>&1
    else
        gpasm -c -p p16f877a -I"$p14/libsdcc/regular" -I"$dev/include/pic14" -o "$o" "$f" >>"$tc/libsdcc.log" 2>&1
    fi || { echo "toolchain: failed on $f" >&2; tail -n 20 "$tc/libsdcc.log" >&2; exit 1; }
    objs+=("$o")
done
mkdir -p "$prefix/lib/pic14"
gplib -c "$prefix/lib/pic14/libsdcc.lib" "${objs[@]}"
touch "$stamp"
echo "toolchain: SDCC $("$prefix/bin/sdcc" -v | head -n1)"
echo "toolchain: libsdcc.lib with ${#objs[@]} objects in $prefix/lib/pic14"
