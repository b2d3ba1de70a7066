/* STM32F407VG: 1 MiB flash in sectors of 16/64/128 KiB, 128 KiB SRAM1+2. */
MEMORY
{
  /* Sectors 0-10: the firmware image. */
  FLASH : ORIGIN = 0x08000000, LENGTH = 896K
  /* Sector 11 (128 KiB): the shield table slot, erased and written alone by
   * `shieldc flash`, so that flashing a table never touches the firmware. */
  TABLE : ORIGIN = 0x080E0000, LENGTH = 128K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}

__shield_table_start = ORIGIN(TABLE);
__shield_table_end = ORIGIN(TABLE) + LENGTH(TABLE);
