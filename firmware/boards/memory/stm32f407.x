/* STM32F407VG: 1 MiB flash in sectors of 16/64/128 KiB, 128 KiB SRAM1+2,
 * 64 KiB CCM RAM. */
MEMORY
{
  /* Sectors 0-7 (4 x 16 + 64 + 3 x 128 KiB): the firmware image. */
  FLASH   : ORIGIN = 0x08000000, LENGTH = 512K
  /* Sector 8: the fail-safe record (`shield_core::failsafe`, from `shieldc
   * fail-safe-record`), the frames sent without a valid table. Written
   * once per vehicle with probe-rs (docs/firmware.md, "The fail-safe
   * record"; `shieldc flash` does not write it), never by the
   * firmware and never by a table update. */
  FAILSAFE : ORIGIN = 0x08080000, LENGTH = 128K
  /* Sector 9: the gateway's anti-rollback record, a log of 16-byte counter
   * records of the highest table security version accepted
   * (`shield_core::security::record`), appended by the firmware (never
   * erased by it; 8192 records fit). `shieldc flash` never writes it: it
   * lies in the board's protected firmware range. */
  SECURITY : ORIGIN = 0x080A0000, LENGTH = 128K
  /* The two shield table slots (A/B updates, `shield_core::slot`), one
   * 128 KiB sector each: slot A = sector 10, slot B = sector 11. Each is
   * erased and written alone by `shieldc flash` (the slot that is not
   * running, table first and slot header last), so that flashing a table
   * never touches the firmware or the running shield. */
  TABLE_A : ORIGIN = 0x080C0000, LENGTH = 128K
  TABLE_B : ORIGIN = 0x080E0000, LENGTH = 128K
  RAM     : ORIGIN = 0x20000000, LENGTH = 128K
  /* The 64 KiB core-coupled RAM (CCM, on the D-bus only, no wait states,
   * no cache in front of it): where the gateway built with `table-in-ram`
   * copies the verified table (`shield_boards::regions::table_ram`), so
   * that table reads do not go through the flash accelerator. No section
   * is placed here. */
  TABLE_RAM : ORIGIN = 0x10000000, LENGTH = 64K
}

__shield_failsafe_start = ORIGIN(FAILSAFE);
__shield_failsafe_end = ORIGIN(FAILSAFE) + LENGTH(FAILSAFE);
__shield_security_start = ORIGIN(SECURITY);
__shield_security_end = ORIGIN(SECURITY) + LENGTH(SECURITY);
__shield_slot_a_start = ORIGIN(TABLE_A);
__shield_slot_a_end = ORIGIN(TABLE_A) + LENGTH(TABLE_A);
__shield_slot_b_start = ORIGIN(TABLE_B);
__shield_slot_b_end = ORIGIN(TABLE_B) + LENGTH(TABLE_B);
__shield_table_ram_start = ORIGIN(TABLE_RAM);
__shield_table_ram_end = ORIGIN(TABLE_RAM) + LENGTH(TABLE_RAM);
