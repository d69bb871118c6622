#!/usr/bin/env bash
# Cargo runner: boots the ELF on QEMU's mps2-an386 (Cortex-M4) with semihosting, decodes its
# defmt output with defmt-print, and exits with the firmware's semihosting exit status
# (124 when the timeout fires). `-icount shift=0` makes one instruction one nanosecond of
# virtual time, so the SysTick counts printed by the firmware are instruction counts / 40.
# FIRMWARE_TIMEOUT (seconds, default 120) bounds the run.
set -uo pipefail
elf="${1:?usage: run.sh ELF}"
timeout "${FIRMWARE_TIMEOUT:-120}" qemu-system-arm \
  -cpu cortex-m4 -machine mps2-an386 -nographic \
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
