//! Feature `table-in-ram`: the chosen table, once verified in flash, is
//! copied into the board's `TABLE_RAM` region
//! (`shield_boards::regions::table_ram`: the STM32F407's core-coupled RAM)
//! and the shield runs from the copy.
//!
//! Why: the step executes the same instructions for every state and
//! proposal, but on the STM32F4 a table read from flash goes through the
//! flash accelerator (ART), whose hit or miss depends on which table line
//! was read before, so the step's *cycles* depend on the data. CCM RAM has
//! no cache and no wait states: every table read takes the same time.
//! (Instruction fetches still go through the ART; the step's code is the
//! same for every state, so what they cost does not depend on the table's
//! data, only on what ran before. docs/firmware.md, "What is constant".)
//!
//! The copy is loaded again with `Table::from_bytes` (structure and CRC);
//! the signature was verified on the flash bytes, which the copy must
//! equal byte for byte, or the flash table is kept. A table larger than the
//! region also stays in flash. Both cases are logged.

use defmt::{info, warn};
use shield_core::Table;

/// `table` copied into the board's `TABLE_RAM` region, or `table` itself
/// when it does not fit or the copy does not load (logged). Called once, at
/// boot.
pub fn place(table: Table<'static>) -> Table<'static> {
    let Some(ram) = shield_boards::regions::table_ram() else {
        warn!("table RAM already in use: the table runs from flash");
        return table;
    };
    let signed = table.signed_bytes();
    let signature = table.signature().unwrap_or(&[]);
    let len = signed.len() + signature.len();
    let available = ram.len();
    if len > available {
        warn!(
            "table of {=usize} B does not fit the {=usize} B table RAM: it runs from flash",
            len, available
        );
        return table;
    }
    let copy: &'static mut [u8] = &mut ram[..len];
    let (head, tail) = copy.split_at_mut(signed.len());
    head.copy_from_slice(signed);
    tail.copy_from_slice(signature);
    let copy: &'static [u8] = copy;
    if copy[..signed.len()] != *signed || copy[signed.len()..] != *signature {
        warn!("the table's copy in RAM differs from flash: the table runs from flash");
        return table;
    }
    match Table::from_bytes(copy) {
        Ok(t) => {
            info!(
                "table copied into RAM at {=usize:#x} ({=usize} B)",
                copy.as_ptr() as usize,
                len
            );
            t
        }
        Err(e) => {
            warn!(
                "the table's copy in RAM does not load ({}): the table runs from flash",
                e
            );
            table
        }
    }
}
