#!/usr/bin/env bash
# Cargo runner (see .cargo/config.toml): boots the ELF on a QEMU MPS2 board with
# semihosting, decodes its defmt output with defmt-print, and exits with the firmware's
# semihosting exit status (124 when the timeout fires).
#   run.sh MACHINE CPU ELF     e.g. run.sh mps2-an386 cortex-m4 target/.../active-irl-firmware
# The config passes the board of each target: mps2-an386 (Cortex-M4F) for
# thumbv7em-none-eabihf, mps2-an385 (Cortex-M3) for thumbv7m-none-eabi. FIRMWARE_MACHINE and
# FIRMWARE_CPU override them. `-icount shift=0` makes one instruction one nanosecond of
# virtual time, so the SysTick counts printed by the firmware are instruction counts / 40.
# FIRMWARE_TIMEOUT (seconds, default 120) bounds the run.
set -uo pipefail
[ "$#" -eq 3 ] || { echo "usage: run.sh MACHINE CPU ELF" >&2; exit 2; }
machine="${FIRMWARE_MACHINE:-$1}"
cpu="${FIRMWARE_CPU:-$2}"
elf="$3"
timeout "${FIRMWARE_TIMEOUT:-120}" qemu-system-arm \
  -cpu "$cpu" -machine "$machine" -nographic \
  -semihosting-config enable=on,target=native \
  -icount shift=0 \
  -kernel "$elf" </dev/null |
  defmt-print --log-format '{L} {s}' -e "$elf"
status=("${PIPESTATUS[@]}")
if [ "${status[0]}" -ne 0 ]; then
  echo "run.sh: qemu exited with status ${status[0]}" >&2
  exit "${status[0]}"
fi
exit "${status[1]}"
