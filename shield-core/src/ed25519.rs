//! Ed25519 verification (RFC 8032 §5.1.7) of table signatures, with
//! `salty`: its Cortex-M4 field arithmetic (UMAAL) on `thumbv7em`, its
//! portable one elsewhere; about 8 KiB of Thumb code where ed25519-compact
//! (64-bit limbs, emulated on a 32-bit core) takes 15 KiB.

use crate::TableError;

/// The order L of the base point, 2^252 + 27742317777372353535851937790883648493,
/// little-endian.
const ORDER: [u8; 32] = [
    0xed, 0xd3, 0xf5, 0x5c, 0x1a, 0x63, 0x12, 0x58, 0xd6, 0x9c, 0xf7, 0xa2, 0xde, 0xf9, 0xde, 0x14,
    0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0x10,
];

/// Whether the little-endian scalar `s` is below [`ORDER`].
fn below_order(s: &[u8]) -> bool {
    // From the most significant byte: the first difference decides.
    for (a, l) in s.iter().rev().zip(ORDER.iter().rev()) {
        if a != l {
            return a < l;
        }
    }
    false
}

/// Checks `signature` (R ‖ S, 64 bytes) over `message` by
/// `public_key`; every failure is [`TableError::BadSignature`].
///
/// The verification equation of salty's `PublicKey::verify`,
/// R = \[S\]B − \[k\]A with k = SHA-512(R ‖ A ‖ M) mod L, composed
/// from its parts so that each big intermediate lives in its own
/// non-inlined function: with salty's portable field arithmetic (16 ×
/// i64 limbs, on the Cortex-M3) `verify` inlined as one function took
/// an 11 KiB stack, above the gateway's 8 KiB RAM budget; split, the
/// frames follow one another instead of adding up.
///
/// Strict encodings as RFC 8032 requires: salty multiplies by the raw
/// 256-bit S, so S ≥ L is rejected here (otherwise S + L would verify
/// too, a second encoding of one signature); R is compared as bytes
/// with the canonical encoding of the computed point, so a
/// non-canonical R fails; a public key that is no curve point fails to
/// decompress. The key is the trusted one built into the firmware, so
/// small-order keys need no separate check.
pub(crate) fn verify(
    public_key: &[u8; 32],
    message: &[u8],
    signature: &[u8],
) -> Result<(), TableError> {
    let signature: &[u8; 64] = signature.try_into().map_err(|_| TableError::BadSignature)?;
    let (r, s) = signature.split_at(32);
    let (r, s): (&[u8; 32], &[u8; 32]) = match (r.try_into(), s.try_into()) {
        (Ok(r), Ok(s)) => (r, s),
        _ => return Err(TableError::BadSignature),
    };
    if !below_order(s) {
        return Err(TableError::BadSignature);
    }
    let minus_a = minus_key(public_key)?;
    let k = challenge(r, public_key, message);
    let minus_ka = times(&k, &minus_a);
    let sb = times(
        &salty::Scalar::from_bytes(s),
        &salty::EdwardsPoint::basepoint(),
    );
    if equals_r(&sb, &minus_ka, r) {
        Ok(())
    } else {
        Err(TableError::BadSignature)
    }
}

/// −A, decompressed from the public key's encoding.
#[inline(never)]
fn minus_key(public_key: &[u8; 32]) -> Result<salty::EdwardsPoint, TableError> {
    let a = salty::CompressedY(*public_key)
        .decompressed()
        .map_err(|_| TableError::BadSignature)?;
    Ok(-&a)
}

/// k = SHA-512(R ‖ A ‖ M) mod L.
#[inline(never)]
fn challenge(r: &[u8; 32], public_key: &[u8; 32], message: &[u8]) -> salty::Scalar {
    let digest = salty::Sha512::new()
        .updated(r)
        .updated(public_key)
        .updated(message)
        .finalize();
    salty::Scalar::from_u512_le(&digest)
}

/// \[k\]P.
#[inline(never)]
fn times(k: &salty::Scalar, p: &salty::EdwardsPoint) -> salty::EdwardsPoint {
    k * p
}

/// Whether \[S\]B + (−\[k\]A) encodes to R.
#[inline(never)]
fn equals_r(sb: &salty::EdwardsPoint, minus_ka: &salty::EdwardsPoint, r: &[u8; 32]) -> bool {
    (sb + minus_ka).compressed().0 == *r
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::vec::Vec;

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex digits"))
            .collect()
    }

    fn key(s: &str) -> [u8; 32] {
        hex(s).try_into().expect("32 bytes")
    }

    /// The test vectors of RFC 8032 §7.1 (TEST 1, 2, 3, 1024, SHA(abc)).
    fn rfc8032() -> [(&'static str, Vec<u8>, &'static str); 5] {
        [
            (
                "d75a980182b10ab7d54bfed3c964073a0ee172f3daa62325af021a68f707511a",
                Vec::new(),
                "e5564300c360ac729086e2cc806e828a84877f1eb8e5d974d873e065224901555fb8821590a33bacc61e39701cf9b46bd25bf5f0595bbe24655141438e7a100b",
            ),
            (
                "3d4017c3e843895a92b70aa74d1b7ebc9c982ccf2ec4968cc0cd55f12af4660c",
                hex("72"),
                "92a009a9f0d4cab8720e820b5f642540a2b27b5416503f8fb3762223ebdb69da085ac1e43e15996e458f3613d0f11d8c387b2eaeb4302aeeb00d291612bb0c00",
            ),
            (
                "fc51cd8e6218a1a38da47ed00230f0580816ed13ba3303ac5deb911548908025",
                hex("af82"),
                "6291d657deec24024827e69c3abe01a30ce548a284743a445e3680d7db5ac3ac18ff9b538d16f290ae67f760984dc6594a7c15e9716ed28dc027beceea1ec40a",
            ),
            (
                "278117fc144c72340f67d0f2316e8386ceffbf2b2428c9c51fef7c597f1d426e",
                hex(concat!(
            "08b8b2b733424243760fe426a4b54908632110a66c2f6591eabd3345e3e4eb98fa6e264bf09efe12",
            "ee50f8f54e9f77b1e355f6c50544e23fb1433ddf73be84d879de7c0046dc4996d9e773f4bc9efe57",
            "38829adb26c81b37c93a1b270b20329d658675fc6ea534e0810a4432826bf58c941efb65d57a338b",
            "bd2e26640f89ffbc1a858efcb8550ee3a5e1998bd177e93a7363c344fe6b199ee5d02e82d522c4fe",
            "ba15452f80288a821a579116ec6dad2b3b310da903401aa62100ab5d1a36553e06203b33890cc9b8",
            "32f79ef80560ccb9a39ce767967ed628c6ad573cb116dbefefd75499da96bd68a8a97b928a8bbc10",
            "3b6621fcde2beca1231d206be6cd9ec7aff6f6c94fcd7204ed3455c68c83f4a41da4af2b74ef5c53",
            "f1d8ac70bdcb7ed185ce81bd84359d44254d95629e9855a94a7c1958d1f8ada5d0532ed8a5aa3fb2",
            "d17ba70eb6248e594e1a2297acbbb39d502f1a8c6eb6f1ce22b3de1a1f40cc24554119a831a9aad6",
            "079cad88425de6bde1a9187ebb6092cf67bf2b13fd65f27088d78b7e883c8759d2c4f5c65adb7553",
            "878ad575f9fad878e80a0c9ba63bcbcc2732e69485bbc9c90bfbd62481d9089beccf80cfe2df16a2",
            "cf65bd92dd597b0707e0917af48bbb75fed413d238f5555a7a569d80c3414a8d0859dc65a46128ba",
            "b27af87a71314f318c782b23ebfe808b82b0ce26401d2e22f04d83d1255dc51addd3b75a2b1ae078",
            "4504df543af8969be3ea7082ff7fc9888c144da2af58429ec96031dbcad3dad9af0dcbaaaf268cb8",
            "fcffead94f3c7ca495e056a9b47acdb751fb73e666c6c655ade8297297d07ad1ba5e43f1bca32301",
            "651339e22904cc8c42f58c30c04aafdb038dda0847dd988dcda6f3bfd15c4b4c4525004aa06eeff8",
            "ca61783aacec57fb3d1f92b0fe2fd1a85f6724517b65e614ad6808d6f6ee34dff7310fdc82aebfd9",
            "04b01e1dc54b2927094b2db68d6f903b68401adebf5a7e08d78ff4ef5d63653a65040cf9bfd4aca7",
            "984a74d37145986780fc0b16ac451649de6188a7dbdf191f64b5fc5e2ab47b57f7f7276cd419c17a",
            "3ca8e1b939ae49e488acba6b965610b5480109c8b17b80e1b7b750dfc7598d5d5011fd2dcc5600a3",
            "2ef5b52a1ecc820e308aa342721aac0943bf6686b64b2579376504ccc493d97e6aed3fb0f9cd71a4",
            "3dd497f01f17c0e2cb3797aa2a2f256656168e6c496afc5fb93246f6b1116398a346f1a641f3b041",
            "e989f7914f90cc2c7fff357876e506b50d334ba77c225bc307ba537152f3f1610e4eafe595f6d9d9",
            "0d11faa933a15ef1369546868a7f3a45a96768d40fd9d03412c091c6315cf4fde7cb68606937380d",
            "b2eaaa707b4c4185c32eddcdd306705e4dc1ffc872eeee475a64dfac86aba41c0618983f8741c5ef",
            "68d3a101e8a3b8cac60c905c15fc910840b94c00a0b9d0",
                )),
                "0aab4c900501b3e24d7cdf4663326a3a87df5e4843b2cbdb67cbf6e460fec350aa5371b1508f9f4528ecea23c436d94b5e8fcd4f681e30a6ac00a9704a188a03",
            ),
            (
                "ec172b93ad5e563bf4932c70e1245034c35467ef2efd4d64ebf819683467e2bf",
                hex(concat!(
                    "ddaf35a193617abacc417349ae20413112e6fa4e89a97ea20a9eeee64b55d39a",
                    "2192992a274fc1a836ba3c23a3feebbd454d4423643ce80e2a9ac94fa54ca49f"
                )),
                "dc2a4459e7369633a52b1bf277839a00201009a3efbf3ecb69bea2186c26b58909351fc9ac90b3ecfdfbc7c66431e0303dca179c138ac17ad9bef1177331a704",
            ),
        ]
    }

    #[test]
    fn accepts_the_rfc8032_vectors() {
        for (pk, message, sig) in rfc8032() {
            assert_eq!(verify(&key(pk), &message, &hex(sig)), Ok(()), "key {pk}");
        }
    }

    #[test]
    fn rejects_changed_messages_signatures_and_keys() {
        let vectors = rfc8032();
        for (i, (pk, message, sig)) in vectors.iter().enumerate() {
            let (pk, sig) = (key(pk), hex(sig));
            let mut longer = message.clone();
            longer.push(0);
            assert_eq!(verify(&pk, &longer, &sig), Err(TableError::BadSignature));
            if let Some(first) = message.first() {
                let mut m = message.clone();
                m[0] = first ^ 1;
                assert_eq!(verify(&pk, &m, &sig), Err(TableError::BadSignature));
            }
            for byte in [0, 31, 32, 63] {
                let mut s = sig.clone();
                s[byte] ^= 0x01;
                assert_eq!(verify(&pk, message, &s), Err(TableError::BadSignature));
            }
            let other = key(vectors[(i + 1) % vectors.len()].0);
            assert_eq!(verify(&other, message, &sig), Err(TableError::BadSignature));
            assert_eq!(
                verify(&pk, message, &sig[..63]),
                Err(TableError::BadSignature)
            );
        }
        // Not a point: y = 2 has no x on the curve.
        let mut not_a_point = [0u8; 32];
        not_a_point[0] = 2;
        let (_, message, sig) = &vectors[0];
        assert_eq!(
            verify(&not_a_point, message, &hex(sig)),
            Err(TableError::BadSignature)
        );
    }

    /// S + L is a second encoding of the same signature (salty takes S
    /// unreduced); RFC 8032 rejects it.
    #[test]
    fn rejects_a_non_canonical_s() {
        for (pk, message, sig) in rfc8032() {
            let sig = hex(sig);
            let mut s = sig.clone();
            let mut carry = 0u16;
            for (b, l) in s[32..].iter_mut().zip(ORDER) {
                let sum = u16::from(*b) + u16::from(l) + carry;
                *b = sum as u8;
                carry = sum >> 8;
            }
            assert_eq!(carry, 0, "S + L fits in 256 bits");
            assert!(!below_order(&s[32..]));
            assert_eq!(
                verify(&key(pk), &message, &s),
                Err(TableError::BadSignature)
            );
        }
        assert!(below_order(&[0; 32]));
        let mut l_minus_1 = ORDER;
        l_minus_1[0] -= 1;
        assert!(below_order(&l_minus_1));
        assert!(!below_order(&ORDER));
    }
}
