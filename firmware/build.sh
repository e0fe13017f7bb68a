#!/usr/bin/env bash
# Build the firmware.
#   bash firmware/build.sh pic    -> build/firmware.hex + .cod (SDCC pic14 + gputils), prints program/RAM use
#   bash firmware/build.sh host   -> build/host/alm-board-host (the virtual board) and build/host/test_core
#   bash firmware/build.sh pic-hang -> build/hang/firmware.cod: test build whose loop hangs at level 20
#                                    (the watchdog test in tests/test_board_gpsim.py)
#   bash firmware/build.sh pic-wdt -> build/wdt/firmware.cod: test build with the watchdog prescaler at 1:2^ALM_WDT_PS
#                                    (default 2 = 1:4, 72 ms in gpsim): the test that no command starves the watchdog
#   bash firmware/build.sh fuzz   -> build/host/fuzz_frames (ASan + UBSan; run: build/host/fuzz_frames 10000000)
#   bash firmware/build.sh        -> host and pic
# The PIC build needs the toolchain from firmware/toolchain.sh.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$here/build"
what="${1:-all}"
CC="${CC:-gcc}"
CFLAGS_HOST=(-std=c99 -O2 -Wall -Wextra -Werror -pedantic -D_XOPEN_SOURCE=700 -D_DEFAULT_SOURCE)

build_host() {
    mkdir -p "$out/host"
    "$CC" "${CFLAGS_HOST[@]}" -o "$out/host/alm-board-host" \
        "$here/core/board.c" "$here/core/mac.c" "$here/core/crc16.c" "$here/hal/host/main.c"
    "$CC" "${CFLAGS_HOST[@]}" -o "$out/host/test_core" \
        "$here/core/board.c" "$here/core/mac.c" "$here/core/crc16.c" "$here/tests/test_core.c"
    echo "host: $out/host/alm-board-host $out/host/test_core"
}

build_fuzz() {
    mkdir -p "$out/host"
    "$CC" -std=c99 -O1 -g -Wall -Wextra -Werror -pedantic -D_DEFAULT_SOURCE -DBOARD_TEST_HOOKS \
        -fsanitize=address,undefined -fno-sanitize-recover=all -o "$out/host/fuzz_frames" \
        "$here/core/board.c" "$here/core/mac.c" "$here/core/crc16.c" "$here/tests/fuzz_frames.c"
    echo "fuzz: $out/host/fuzz_frames"
}

build_pic() {
    local sdcc="$here/.toolchain/sdcc/bin/sdcc"
    local lib="$here/.toolchain/sdcc/lib/pic14/libsdcc.lib"
    if [[ ! -x "$sdcc" || ! -f "$lib" ]]; then
        echo "build.sh: SDCC pic14 toolchain missing; run: bash firmware/toolchain.sh" >&2
        exit 1
    fi
    local obj="$out/${1:-pic}" dest="$out${2:-}"
    rm -rf "$obj"
    mkdir -p "$obj" "$dest"
    local flags=(-mpic14 -p16f877a -c --std-c99 --opt-code-size --no-warn-non-free
                 -I"$here/.toolchain/sdcc/share/sdcc/include" ${3:-})
    local objs=()
    for src in core/board.c core/mac.c core/crc16.c hal/pic16f877a/sfr.c hal/pic16f877a/main.c; do
        local o="$obj/$(basename "${src%.c}").o"
        "$sdcc" "${flags[@]}" -o "$o" "$here/$src"
        objs+=("$o")
    done
    gplink -q -m -w -s /usr/share/gputils/lkr/16f877a_g.lkr -o "$obj/firmware.hex" "${objs[@]}" "$lib"
    cp "$obj/firmware.hex" "$obj/firmware.cod" "$dest/"
    python3 "$here/memuse.py" "$obj/firmware.map" | tee "$dest/memuse.txt"
}

case "$what" in
    host) build_host ;;
    pic) build_pic ;;
    pic-hang) build_pic hang-obj /hang -DALM_TEST_HANG ;;
    pic-wdt) build_pic wdt-obj /wdt "-DALM_TEST_WDT_PS=${ALM_WDT_PS:-2}" ;;
    fuzz) build_fuzz ;;
    all) build_host; build_pic ;;
    *) echo "usage: build.sh [host|pic|pic-hang|pic-wdt|fuzz|all]" >&2; exit 2 ;;
esac
