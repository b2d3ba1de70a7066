/* ARM MPS2 with the AN385 (Cortex-M3) or AN386 (Cortex-M4F) FPGA image.
 * Both images share this memory map: ZBT SSRAM1 (4 MiB) at 0x0000_0000 holds
 * code, SSRAM2/3 (4 MiB) at 0x2000_0000 holds data. QEMU models SSRAM1 as RAM,
 * so `-device loader,file=...,addr=...` can place a table or a test script
 * in it before reset, as a flash programmer would on a board. */
MEMORY
{
  /* The firmware image (vector table, code, read-only data). */
  FLASH   : ORIGIN = 0x00000000, LENGTH = 192K
  /* The two shield table slots (A/B updates, `shield_core::slot`): each a
   * 16-byte slot header and the table. Never written by the firmware; a
   * table is flashed (on QEMU: loaded) separately, so a new shield needs no
   * rebuild. The on-target tests of shield-core place a bare table (no slot
   * header) at the start of slot A.
   * QEMU: -device loader,file=slot.bin,addr=0x00030000 (A) or 0x00040000 (B) */
  TABLE_A : ORIGIN = 0x00030000, LENGTH = 64K
  TABLE_B : ORIGIN = 0x00040000, LENGTH = 64K
  /* Scripts of the on-target tests (qemu-tests only; the gateway ignores it).
   * QEMU: -device loader,file=script.bin,addr=0x00050000 */
  SCRIPT  : ORIGIN = 0x00050000, LENGTH = 256K
  /* The gateway's anti-rollback record: a log of 16-byte counter records of
   * the highest table security version accepted (`shield_core::security::
   * record`). Written by the firmware only (RAM-backed on QEMU, so it lasts
   * for one run; zeros = erased).
   * QEMU: -device loader,file=record.bin,addr=0x00090000 */
  SECURITY : ORIGIN = 0x00090000, LENGTH = 4K
  /* The fail-safe record (`shield_core::failsafe`, from `shieldc
   * fail-safe-record`): the frames sent without a valid table.
   * QEMU: -device loader,file=failsafe.bin,addr=0x00091000 */
  FAILSAFE : ORIGIN = 0x00091000, LENGTH = 4K
  RAM     : ORIGIN = 0x20000000, LENGTH = 64K
  /* Where the gateway built with `table-in-ram` copies the verified table
   * (`shield_boards::regions::table_ram`): SSRAM above `RAM`, no section
   * is placed here. */
  TABLE_RAM : ORIGIN = 0x20010000, LENGTH = 64K
}

__shield_slot_a_start = ORIGIN(TABLE_A);
__shield_slot_a_end = ORIGIN(TABLE_A) + LENGTH(TABLE_A);
__shield_slot_b_start = ORIGIN(TABLE_B);
__shield_slot_b_end = ORIGIN(TABLE_B) + LENGTH(TABLE_B);
__shield_failsafe_start = ORIGIN(FAILSAFE);
__shield_failsafe_end = ORIGIN(FAILSAFE) + LENGTH(FAILSAFE);
__shield_security_start = ORIGIN(SECURITY);
__shield_security_end = ORIGIN(SECURITY) + LENGTH(SECURITY);
__test_script_start = ORIGIN(SCRIPT);
__test_script_end = ORIGIN(SCRIPT) + LENGTH(SCRIPT);
__shield_table_ram_start = ORIGIN(TABLE_RAM);
__shield_table_ram_end = ORIGIN(TABLE_RAM) + LENGTH(TABLE_RAM);
