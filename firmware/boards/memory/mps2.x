/* ARM MPS2 with the AN385 (Cortex-M3) or AN386 (Cortex-M4F) FPGA image.
 * Both images share this memory map: ZBT SSRAM1 (4 MiB) at 0x0000_0000 holds
 * code, SSRAM2/3 (4 MiB) at 0x2000_0000 holds data. QEMU models SSRAM1 as RAM,
 * so `-device loader,file=...,addr=...` can place a table or a test script
 * in it before reset, as a flash programmer would on a board. */
MEMORY
{
  /* The firmware image (vector table, code, read-only data). */
  FLASH  : ORIGIN = 0x00000000, LENGTH = 192K
  /* The shield table slot. Never written by the firmware; the table is
   * flashed (on QEMU: loaded) separately, so a new shield needs no rebuild.
   * QEMU: -device loader,file=shield.bin,addr=0x00030000 */
  TABLE  : ORIGIN = 0x00030000, LENGTH = 64K
  /* Scripts of the on-target tests (qemu-tests only; the gateway ignores it).
   * QEMU: -device loader,file=script.bin,addr=0x00040000 */
  SCRIPT : ORIGIN = 0x00040000, LENGTH = 256K
  RAM    : ORIGIN = 0x20000000, LENGTH = 64K
}

__shield_table_start = ORIGIN(TABLE);
__shield_table_end = ORIGIN(TABLE) + LENGTH(TABLE);
__test_script_start = ORIGIN(SCRIPT);
__test_script_end = ORIGIN(SCRIPT) + LENGTH(SCRIPT);
