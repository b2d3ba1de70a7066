//! CRC-32 (IEEE 802.3 / ISO-HDLC: reflected polynomial `0xEDB88320`,
//! initial value and final XOR `0xFFFFFFFF`), the checksum of zip, PNG and
//! Ethernet. `crc32(b"123456789") == 0xCBF43926`.
//!
//! On the target it is hand-written, because it is ten lines and is only
//! used at load time: four bits at a time from a 16-entry table (64 bytes,
//! built at compile time). The byte-wise form's 1 KiB table would be twice
//! as fast but costs 960 bytes of the gateway's 32 KiB flash budget, for a
//! checksum computed once per boot. With the `std` feature (the host
//! compiler and tools, which check tables of many megabytes) it is
//! `crc32fast`, which computes the same function with the CPU's carry-less
//! multiply where there is one; a test checks that both agree.

#[cfg_attr(feature = "std", allow(dead_code))] // kept for the agreement test
const TABLE: [u32; 16] = {
    let mut t = [0u32; 16];
    let mut i = 0;
    while i < 16 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 4 {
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
    #[cfg(feature = "std")]
    {
        crc32fast::hash(data)
    }
    #[cfg(not(feature = "std"))]
    {
        nibblewise(data)
    }
}

/// The nibble-wise table implementation (the one the target runs): the
/// low nibble of each byte first, as the reflected CRC processes bits.
#[cfg_attr(feature = "std", allow(dead_code))] // kept for the agreement test
fn nibblewise(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c ^= b as u32;
        c = TABLE[(c & 0xF) as usize] ^ (c >> 4);
        c = TABLE[(c & 0xF) as usize] ^ (c >> 4);
    }
    !c
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    #[test]
    fn crc32fast_and_the_target_implementation_agree() {
        assert_eq!(nibblewise(b"123456789"), 0xCBF4_3926);
        // Lengths around the SIMD block sizes, over a pseudo-random stream.
        let mut x = 0x9E37_79B9u32;
        let data: std::vec::Vec<u8> = (0..5000)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                x as u8
            })
            .collect();
        for len in (0..200).chain([255, 256, 257, 1023, 1024, 4099, 5000]) {
            assert_eq!(
                crc32(&data[..len]),
                nibblewise(&data[..len]),
                "length {len}"
            );
        }
    }
}
