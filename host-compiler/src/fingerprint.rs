//! The 64-bit fingerprint of a table's sources, stored in its header.
//!
//! FNV-1a 64 over the length-prefixed parts (model bytes, formula text,
//! options), so that `("ab", "c")` and `("a", "bc")` differ. It identifies
//! which sources a table came from; it is not a security measure (tables
//! are authenticated by signatures).

/// Incremental fingerprint of length-prefixed parts.
#[derive(Debug, Clone, Copy)]
pub struct Fingerprint(u64);

impl Default for Fingerprint {
    fn default() -> Self {
        Fingerprint(0xcbf2_9ce4_8422_2325)
    }
}

impl Fingerprint {
    /// A fresh fingerprint.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one part.
    pub fn part(mut self, bytes: &[u8]) -> Self {
        for &b in (bytes.len() as u64).to_le_bytes().iter().chain(bytes) {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
        self
    }

    /// The 64-bit value.
    pub fn finish(self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_are_length_prefixed() {
        let a = Fingerprint::new().part(b"ab").part(b"c").finish();
        let b = Fingerprint::new().part(b"a").part(b"bc").finish();
        assert_ne!(a, b);
        assert_eq!(a, Fingerprint::new().part(b"ab").part(b"c").finish());
    }
}
