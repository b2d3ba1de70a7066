//! CRC-32 (IEEE 802.3 / ISO-HDLC: reflected polynomial `0xEDB88320`,
//! initial value and final XOR `0xFFFFFFFF`), the checksum of zip, PNG and
//! Ethernet. `crc32(b"123456789") == 0xCBF43926`.
//!
//! Hand-written because it is ten lines and is only used at load time; the
//! 1 KiB table is built at compile time.

const TABLE: [u32; 256] = {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 == 1 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// The CRC-32 of `data`.
///
/// ```
/// assert_eq!(shield_core::crc32::crc32(b"123456789"), 0xCBF4_3926);
/// ```
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c = TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}
