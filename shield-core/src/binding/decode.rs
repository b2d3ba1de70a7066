//! Decoding the binding section in place.
//!
//! The section is the postcard encoding of [`BindingSpec`] (written on the
//! host with serde). Decoding it through serde builds every `heapless`
//! vector and struct as a temporary and moves it several times: on a
//! Cortex-M that took a 4.2 KiB stack frame plus a second copy of the
//! 1.3 KiB spec, more than half the gateway's RAM budget. This module reads
//! the same bytes directly into an existing [`BindingSpec`] (inside the
//! [`Gateway`](super::Gateway)), one element at a time, in a frame of a few
//! hundred bytes.
//!
//! It implements exactly the subset of the postcard wire format the section
//! uses (postcard 1.x, a stable format): `u8` and `bool` as one byte (a
//! bool must be 0 or 1), other integers as LEB128 varints (signed ones
//! zig-zag encoded; a varint longer than its type or with bits beyond it is
//! invalid), `Option` as a 0/1 tag and the value, an enum as a varint
//! variant index and its fields, a sequence or byte string as a varint
//! length and its items, fixed arrays and structs as their items in order.
//! The unit tests decode the same bytes with serde's derive and require
//! identical results, accepted or rejected, on valid and on mutated input.

use super::checksum::{ChecksumKind, ChecksumSpec, DataIdMode, DATA_ID_LIST_LEN};
use super::layout::{ByteOrder, Layout};
use super::spec::{
    AffineSpec, BindingSpec, CommandSpec, CounterMode, CounterSpec, MessageSpec, SignalSpec,
    Source, Transport, VariableSpec, AFFINE_DIM,
};
use super::BindingError;

/// A cursor over the section's bytes.
struct Reader<'a> {
    bytes: &'a [u8],
}

/// Every decoding error is the same to the caller: not a valid section.
const BAD: BindingError = BindingError::Malformed;

impl<'a> Reader<'a> {
    fn u8(&mut self) -> Result<u8, BindingError> {
        let (&b, rest) = self.bytes.split_first().ok_or(BAD)?;
        self.bytes = rest;
        Ok(b)
    }

    fn bool(&mut self) -> Result<bool, BindingError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(BAD),
        }
    }

    /// An unsigned varint of at most `bits` bits (16, 32 or 64).
    fn varint(&mut self, bits: u32) -> Result<u64, BindingError> {
        let max_bytes = bits.div_ceil(7);
        // The last byte may only carry the bits that are left.
        let last_max = (1u16 << (bits % 7)) - 1;
        let mut out = 0u64;
        for i in 0..max_bytes {
            let b = self.u8()?;
            out |= ((b & 0x7F) as u64) << (7 * i);
            if b & 0x80 == 0 {
                if i == max_bytes - 1 && b as u16 > last_max {
                    return Err(BAD);
                }
                return Ok(out);
            }
        }
        Err(BAD)
    }

    fn u16(&mut self) -> Result<u16, BindingError> {
        Ok(self.varint(16)? as u16)
    }

    fn u32(&mut self) -> Result<u32, BindingError> {
        Ok(self.varint(32)? as u32)
    }

    fn i32(&mut self) -> Result<i32, BindingError> {
        let n = self.u32()?;
        Ok(((n >> 1) as i32) ^ -((n & 1) as i32))
    }

    fn i64(&mut self) -> Result<i64, BindingError> {
        let n = self.varint(64)?;
        Ok(((n >> 1) as i64) ^ -((n & 1) as i64))
    }

    /// A sequence length, which must not exceed `capacity`.
    fn len(&mut self, capacity: usize) -> Result<usize, BindingError> {
        let n = self.u32()? as usize;
        if n > capacity {
            return Err(BAD);
        }
        Ok(n)
    }

    /// A borrowed byte string.
    fn bytes(&mut self) -> Result<&'a [u8], BindingError> {
        let n = self.u32()? as usize;
        if n > self.bytes.len() {
            return Err(BAD);
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }

    /// An enum variant index below `variants`.
    fn variant(&mut self, variants: u32) -> Result<u32, BindingError> {
        let v = self.u32()?;
        if v >= variants {
            return Err(BAD);
        }
        Ok(v)
    }

    fn layout(&mut self) -> Result<Layout, BindingError> {
        Ok(Layout {
            start: self.u8()?,
            len: self.u8()?,
            order: match self.variant(3)? {
                0 => ByteOrder::Intel,
                1 => ByteOrder::Motorola,
                _ => ByteOrder::Dsdl,
            },
            signed: self.bool()?,
            offset: self.u8()?,
            float: self.bool()?,
        })
    }

    fn checksum_kind(&mut self) -> Result<ChecksumKind, BindingError> {
        Ok(match self.variant(9)? {
            0 => ChecksumKind::Toyota,
            1 => ChecksumKind::Xor,
            2 => ChecksumKind::Sum,
            3 => ChecksumKind::E2eP1 {
                data_id: self.u16()?,
                mode: match self.variant(3)? {
                    0 => DataIdMode::Both,
                    1 => DataIdMode::Alt,
                    _ => DataIdMode::Low,
                },
                counter: self.layout()?,
            },
            4 => {
                let mut data_ids = [0u8; DATA_ID_LIST_LEN];
                for d in data_ids.iter_mut() {
                    *d = self.u8()?;
                }
                ChecksumKind::E2eP2 {
                    data_ids,
                    counter: self.layout()?,
                }
            }
            5 => ChecksumKind::Honda,
            6 => ChecksumKind::HyundaiNibble,
            7 => ChecksumKind::HyundaiCrc8,
            _ => ChecksumKind::Tesla,
        })
    }

    fn message(&mut self) -> Result<MessageSpec, BindingError> {
        let key = self.u32()?;
        let len = self.u8()?;
        let checksum = if self.bool_tag()? {
            Some(ChecksumSpec {
                layout: self.layout()?,
                kind: self.checksum_kind()?,
                init: self.u8()?,
            })
        } else {
            None
        };
        let counter = if self.bool_tag()? {
            Some(CounterSpec {
                layout: self.layout()?,
                mode: match self.variant(3)? {
                    0 => CounterMode::Keep,
                    1 => CounterMode::Own,
                    _ => CounterMode::Check {
                        max_gap: self.u8()?,
                    },
                },
            })
        } else {
            None
        };
        Ok(MessageSpec {
            key,
            len,
            checksum,
            counter,
            signature: self.varint(64)?,
        })
    }

    /// The tag of an `Option`: 0 none, 1 some.
    fn bool_tag(&mut self) -> Result<bool, BindingError> {
        self.bool()
    }

    fn signal(&mut self) -> Result<SignalSpec, BindingError> {
        Ok(SignalSpec {
            message: self.u8()?,
            layout: self.layout()?,
            timeout_us: self.u32()?,
        })
    }

    fn variable(&mut self) -> Result<VariableSpec, BindingError> {
        let lo = self.i32()?;
        let hi = self.i32()?;
        let source = match self.variant(2)? {
            0 => Source::Bins {
                signal: self.u8()?,
                first: self.u16()?,
                descending: self.bool()?,
            },
            _ => Source::Affine {
                map: self.u8()?,
                row: self.u8()?,
            },
        };
        Ok(VariableSpec { lo, hi, source })
    }

    fn affine(&mut self) -> Result<AffineSpec, BindingError> {
        let mut m = AffineSpec {
            num_inputs: self.u8()?,
            inputs: [0; AFFINE_DIM],
            weights: [[0; AFFINE_DIM]; AFFINE_DIM],
            bias: [0; AFFINE_DIM],
        };
        for x in m.inputs.iter_mut() {
            *x = self.u8()?;
        }
        for row in m.weights.iter_mut() {
            for w in row.iter_mut() {
                *w = self.i64()?;
            }
        }
        for b in m.bias.iter_mut() {
            *b = self.i64()?;
        }
        Ok(m)
    }
}

/// Reads `n` items with `item` into `out` (cleared first).
fn read_vec<'a, T, const N: usize>(
    r: &mut Reader<'a>,
    out: &mut heapless::Vec<T, N>,
    item: fn(&mut Reader<'a>) -> Result<T, BindingError>,
) -> Result<(), BindingError> {
    out.clear();
    let n = r.len(N)?;
    for _ in 0..n {
        let v = item(r)?;
        out.push(v).map_err(|_| BAD)?;
    }
    Ok(())
}

impl<'a> BindingSpec<'a> {
    /// An empty spec (no messages, signals or variables, version 0), the
    /// starting point of [`decode_in_place`](BindingSpec::decode_in_place).
    pub const fn empty() -> BindingSpec<'a> {
        BindingSpec {
            version: 0,
            options: 0,
            transport: Transport::Can,
            messages: heapless::Vec::new(),
            signals: heapless::Vec::new(),
            variables: heapless::Vec::new(),
            affine: heapless::Vec::new(),
            thresholds: &[],
            command: CommandSpec {
                message: 0,
                layout: Layout::dbc(0, 0, ByteOrder::Intel, false),
                descending: false,
                thresholds: &[],
                bin_action: heapless::Vec::new(),
                send: &[],
                sets: heapless::Vec::new(),
                set_send: &[],
            },
            blocked: heapless::Vec::new(),
        }
    }

    /// Decodes the section `bytes` (all of it) into `self`, overwriting
    /// every field, without building a temporary spec: this is how the
    /// gateway decodes on the target. Same result as
    /// [`from_bytes`](BindingSpec::from_bytes); on an error `self` holds a
    /// partial decoding and must not be used. Does not validate.
    pub fn decode_in_place(&mut self, bytes: &'a [u8]) -> Result<(), BindingError> {
        let mut r = Reader { bytes };
        self.version = r.u8()?;
        // The version first: a section of another version has another
        // layout, and the error must say so rather than "malformed".
        if self.version != super::BINDING_VERSION {
            return Err(BindingError::UnsupportedVersion(self.version));
        }
        self.options = r.u8()?;
        self.transport = match r.variant(3)? {
            0 => Transport::Can,
            1 => Transport::Mavlink,
            _ => Transport::DroneCan,
        };
        read_vec(&mut r, &mut self.messages, Reader::message)?;
        read_vec(&mut r, &mut self.signals, Reader::signal)?;
        read_vec(&mut r, &mut self.variables, Reader::variable)?;
        read_vec(&mut r, &mut self.affine, Reader::affine)?;
        self.thresholds = r.bytes()?;
        let c = &mut self.command;
        c.message = r.u8()?;
        c.layout = r.layout()?;
        c.descending = r.bool()?;
        c.thresholds = r.bytes()?;
        read_vec(&mut r, &mut c.bin_action, Reader::u8)?;
        c.send = r.bytes()?;
        read_vec(&mut r, &mut c.sets, Reader::layout)?;
        c.set_send = r.bytes()?;
        read_vec(&mut r, &mut self.blocked, Reader::u32)?;
        if !r.bytes.is_empty() {
            return Err(BAD);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::binding::{BINDING_VERSION, MAX_BLOCKED, MAX_COMMAND_SETS};
    use crate::MAX_ACTIONS;
    use proptest::prelude::*;
    use std::vec::Vec;

    /// The reference: serde's derive through postcard, as `from_bytes` did
    /// before this module existed.
    fn serde_decode(bytes: &[u8]) -> Result<BindingSpec<'_>, BindingError> {
        // The version byte is checked before the rest is read.
        match bytes.first() {
            Some(&v) if v != BINDING_VERSION => return Err(BindingError::UnsupportedVersion(v)),
            _ => {}
        }
        let (spec, rest): (BindingSpec<'_>, &[u8]) =
            postcard::take_from_bytes(bytes).map_err(|_| BindingError::Malformed)?;
        if !rest.is_empty() {
            return Err(BindingError::Malformed);
        }
        if spec.version != BINDING_VERSION {
            return Err(BindingError::UnsupportedVersion(spec.version));
        }
        Ok(spec)
    }

    fn in_place(bytes: &[u8]) -> Result<BindingSpec<'_>, BindingError> {
        let mut spec = BindingSpec::empty();
        spec.decode_in_place(bytes)?;
        Ok(spec)
    }

    fn layouts() -> impl Strategy<Value = Layout> {
        (
            any::<u8>(),
            any::<u8>(),
            0u8..3,
            any::<bool>(),
            any::<u8>(),
            any::<bool>(),
        )
            .prop_map(|(start, len, order, signed, offset, float)| Layout {
                start,
                len,
                order: [ByteOrder::Intel, ByteOrder::Motorola, ByteOrder::Dsdl][order as usize],
                signed,
                offset,
                float,
            })
    }

    fn messages() -> impl Strategy<Value = MessageSpec> {
        (
            any::<u32>(),
            any::<u8>(),
            proptest::option::of((layouts(), kinds(), any::<u8>())),
            proptest::option::of((layouts(), 0u8..3, any::<u8>())),
            any::<u64>(),
        )
            .prop_map(|(key, len, cs, ctr, signature)| MessageSpec {
                key,
                len,
                checksum: cs.map(|(layout, kind, init)| ChecksumSpec { layout, kind, init }),
                counter: ctr.map(|(layout, mode, max_gap)| CounterSpec {
                    layout,
                    mode: match mode {
                        0 => CounterMode::Keep,
                        1 => CounterMode::Own,
                        _ => CounterMode::Check { max_gap },
                    },
                }),
                signature,
            })
    }

    fn kinds() -> impl Strategy<Value = ChecksumKind> {
        prop_oneof![
            Just(ChecksumKind::Toyota),
            Just(ChecksumKind::Xor),
            Just(ChecksumKind::Sum),
            (any::<u16>(), 0u8..3, layouts()).prop_map(|(data_id, m, counter)| {
                ChecksumKind::E2eP1 {
                    data_id,
                    mode: [DataIdMode::Both, DataIdMode::Alt, DataIdMode::Low][m as usize],
                    counter,
                }
            }),
            (any::<[u8; DATA_ID_LIST_LEN]>(), layouts())
                .prop_map(|(data_ids, counter)| ChecksumKind::E2eP2 { data_ids, counter }),
            Just(ChecksumKind::Honda),
            Just(ChecksumKind::HyundaiNibble),
            Just(ChecksumKind::HyundaiCrc8),
            Just(ChecksumKind::Tesla),
        ]
    }

    fn variables() -> impl Strategy<Value = VariableSpec> {
        (
            any::<i32>(),
            any::<i32>(),
            prop_oneof![
                (any::<u8>(), any::<u16>(), any::<bool>()).prop_map(
                    |(signal, first, descending)| {
                        Source::Bins {
                            signal,
                            first,
                            descending,
                        }
                    }
                ),
                (any::<u8>(), any::<u8>()).prop_map(|(map, row)| Source::Affine { map, row }),
            ],
        )
            .prop_map(|(lo, hi, source)| VariableSpec { lo, hi, source })
    }

    fn affines() -> impl Strategy<Value = AffineSpec> {
        (
            any::<u8>(),
            any::<[u8; AFFINE_DIM]>(),
            any::<[[i64; AFFINE_DIM]; AFFINE_DIM]>(),
            any::<[i64; AFFINE_DIM]>(),
        )
            .prop_map(|(num_inputs, inputs, weights, bias)| AffineSpec {
                num_inputs,
                inputs,
                weights,
                bias,
            })
    }

    /// The owned parts of a random spec (the borrowed byte strings are cut
    /// from one blob): options, messages, signals, variables, affine maps,
    /// the blob, and the command's message, layout, descending and bins.
    type Parts = (
        (u8, u8, Vec<u32>),
        Vec<MessageSpec>,
        Vec<(u8, Layout, u32)>,
        Vec<VariableSpec>,
        Vec<AffineSpec>,
        Vec<u8>,
        (u8, Layout, bool, Vec<u8>, Vec<Layout>),
    );

    fn parts() -> impl Strategy<Value = Parts> {
        (
            (
                any::<u8>(),
                0u8..3,
                proptest::collection::vec(any::<u32>(), 0..=MAX_BLOCKED),
            ),
            proptest::collection::vec(messages(), 0..=16),
            proptest::collection::vec((any::<u8>(), layouts(), any::<u32>()), 0..=16),
            proptest::collection::vec(variables(), 0..=8),
            proptest::collection::vec(affines(), 0..=2),
            proptest::collection::vec(any::<u8>(), 0..200),
            (
                any::<u8>(),
                layouts(),
                any::<bool>(),
                proptest::collection::vec(any::<u8>(), 0..=MAX_ACTIONS),
                proptest::collection::vec(layouts(), 0..=MAX_COMMAND_SETS),
            ),
        )
    }

    fn encode(p: &Parts) -> Vec<u8> {
        let blob = &p.5;
        let spec = BindingSpec {
            version: BINDING_VERSION,
            options: p.0 .0,
            transport: [Transport::Can, Transport::Mavlink, Transport::DroneCan][p.0 .1 as usize],
            messages: heapless::Vec::from_slice(&p.1).unwrap(),
            signals: p
                .2
                .iter()
                .map(|&(message, layout, timeout_us)| SignalSpec {
                    message,
                    layout,
                    timeout_us,
                })
                .collect(),
            variables: heapless::Vec::from_slice(&p.3).unwrap(),
            affine: heapless::Vec::from_slice(&p.4).unwrap(),
            thresholds: &blob[..blob.len() / 3],
            command: CommandSpec {
                message: p.6 .0,
                layout: p.6 .1,
                descending: p.6 .2,
                thresholds: &blob[blob.len() / 3..blob.len() / 2],
                bin_action: heapless::Vec::from_slice(&p.6 .3).unwrap(),
                send: &blob[blob.len() / 2..blob.len() * 3 / 4],
                sets: heapless::Vec::from_slice(&p.6 .4).unwrap(),
                set_send: &blob[blob.len() * 3 / 4..],
            },
            blocked: heapless::Vec::from_slice(&p.0 .2).unwrap(),
        };
        postcard::to_stdvec(&spec).unwrap()
    }

    #[test]
    fn the_example_binding_decodes_like_serde() {
        let (_, binding) = crate::binding::example();
        let ours = in_place(&binding).unwrap();
        assert_eq!(ours, serde_decode(&binding).unwrap());
        assert_eq!(BindingSpec::from_bytes(&binding).unwrap(), ours);
        // Every truncation and every single-byte change: same verdict.
        for cut in 0..binding.len() {
            assert_eq!(
                in_place(&binding[..cut]),
                serde_decode(&binding[..cut]),
                "cut {cut}"
            );
        }
        // Every value of every byte (the section is short: ~20 000 decodings).
        for i in 0..binding.len() {
            for v in 0..=255u8 {
                let mut b = binding.clone();
                b[i] = v;
                assert_eq!(in_place(&b), serde_decode(&b), "byte {i} = {v:#x}");
            }
        }
        let mut long = binding.clone();
        long.push(0);
        assert_eq!(in_place(&long), Err(BindingError::Malformed));
    }

    #[test]
    fn decoding_reuses_a_spec() {
        let (_, binding) = crate::binding::example();
        let mut spec = BindingSpec::empty();
        spec.decode_in_place(&binding).unwrap();
        spec.decode_in_place(&binding).unwrap();
        assert_eq!(spec, serde_decode(&binding).unwrap());
    }

    #[test]
    fn over_long_and_oversized_varints_are_rejected() {
        let mut r = Reader {
            bytes: &[0xFF, 0xFF, 0xFF, 0xFF, 0x0F],
        };
        assert_eq!(r.u32(), Ok(u32::MAX));
        let mut r = Reader {
            bytes: &[0xFF, 0xFF, 0xFF, 0xFF, 0x1F],
        };
        assert_eq!(r.u32(), Err(BAD));
        let mut r = Reader {
            bytes: &[0x80, 0x80, 0x80, 0x80, 0x80, 0x00],
        };
        assert_eq!(r.u32(), Err(BAD));
        let mut r = Reader { bytes: &[0x03] };
        assert_eq!(r.i32(), Ok(-2));
        let mut r = Reader {
            bytes: &[0xFF, 0xFF, 0x03],
        };
        assert_eq!(r.u16(), Ok(u16::MAX));
        let mut r = Reader {
            bytes: &[0xFF, 0xFF, 0x04],
        };
        assert_eq!(r.u16(), Err(BAD));
    }

    proptest! {
        #[test]
        fn random_specs_decode_like_serde(p in parts(), flips in proptest::collection::vec((any::<usize>(), 1u8..=255), 0..3)) {
            let bytes = encode(&p);
            let ours = in_place(&bytes);
            prop_assert!(ours.is_ok());
            prop_assert_eq!(&ours, &serde_decode(&bytes));
            let mut bad = bytes.clone();
            for (i, x) in flips {
                let n = bad.len();
                bad[i % n] ^= x;
            }
            prop_assert_eq!(in_place(&bad), serde_decode(&bad));
            let cut = bytes.len() / 2;
            prop_assert_eq!(in_place(&bytes[..cut]), serde_decode(&bytes[..cut]));
        }
    }
}
