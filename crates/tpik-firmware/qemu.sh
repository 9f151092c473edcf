#!/usr/bin/env bash
# Runs a firmware ELF on QEMU's mps2-an386 (Cortex-M4F) with semihosting: its output on
# stdout, its exit code the firmware's. `-icount shift=0` makes QEMU advance virtual time by
# exactly 1 ns per instruction, so the SysTick (25 MHz) counts one tick per 40 instructions
# and every count is deterministic. The cargo runner of thumbv7em-none-eabihf; the host test
# (tests/qemu.rs) calls it too. QEMU_TIMEOUT (seconds, default 120) bounds the run.
set -euo pipefail
elf=${1:?usage: qemu.sh FIRMWARE.elf}
exec timeout --foreground "${QEMU_TIMEOUT:-120}" qemu-system-arm \
    -machine mps2-an386 -cpu cortex-m4 \
    -nographic -monitor none -serial none \
    -semihosting-config enable=on,target=native \
    -icount shift=0 \
    -kernel "$elf"
