//! An adaptive grid's point set in format version 2: grouped by
//! hierarchical subspace, each subspace's points as sorted positions
//! Golomb-Rice coded, so that a point costs a few bits instead of the 15
//! bytes of version 1 (levels and indices written out).
//!
//! Why this works: a point's subspace (its slot vector, [`crate::basis`])
//! is shared by all the points of that subspace, so it is written once; what
//! is left is the point's packed position inside the subspace (`k_j =
//! (i_j - 1) / 2` in `l_j - 1` bits per dimension, as in the regular
//! layout). Sorted, the gaps between positions are small where refinement
//! filled a region, and a Rice code with the best parameter for the
//! subspace takes about `2 + log2(mean gap)` bits per point: 1 bit for a
//! full subspace.
//!
//! The same coding serves every dimension (format version 3, grids of 2
//! to 10 dimensions): only the table's slot count per subspace changes.
//!
//! Layout, little-endian:
//!
//! | bytes | field |
//! | --- | --- |
//! | 4 | subspaces `S`, u32 |
//! | `d + 2` to `d + 10` x `S` | per subspace: `d` slots (u8; `d` = 3 in version 2, the header's dimension in version 3), the Rice parameter `k` (u8), the point count (LEB128, at most 9 bytes) |
//! | 8 | the bit stream's length in bytes, u64 |
//! | that | per subspace in table order, per point in increasing position: the gap `p_0` or `p_m - p_(m-1) - 1` as `q = gap >> k` one-bits, a zero bit, then the low `k` bits; bits fill each byte from its lowest, and the last byte's unused bits are 0 |
//!
//! The points come out in that order (subspaces in the order the grid met
//! them, then by position); the surpluses follow in the same order. The
//! grid's subspaces keep their order, so evaluation sums in the same order
//! and gives bit-identical values.
//!
//! Reading trusts nothing: each slot must exist in the basis, no subspace
//! may appear twice, counts must sum to the header's point count (checked
//! before anything is allocated), positions must increase and stay inside
//! their subspace, and the stream must end exactly where the table says.
//! [`crate::AdaptiveGrid::from_points`] then checks the points themselves.

use crate::basis::{slot_bits, slot_level, slot_of, Basis, LEFT, RIGHT};
use crate::nd::{NdGrid, NdPoint, MAX_DIM};
use crate::regular::{GridPoint, DIM};
use std::collections::HashMap;

/// The fewest bytes of one subspace's table entry in `dim` dimensions:
/// its slots, the Rice parameter and a 1-byte count.
fn min_entry_len(dim: usize) -> usize {
    dim + 1 + 1
}
/// The most position bits a subspace may have: positions are u64, and a
/// subspace of 2^64 points could not be counted (3D subspaces have at most
/// 57, a 10-dimensional one of level 20 in every dimension 190).
const MAX_BITS: u32 = 63;
/// The most bytes of a LEB128 count: 9 x 7 bits hold any count up to 2^57.
const MAX_COUNT_LEN: usize = 9;

/// Why a version-2 point set could not be read.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
pub enum PointSetError {
    #[error("the point table ends early: {0}")]
    Truncated(&'static str),
    #[error("the point table lists {subspaces} subspaces, more than its {points} points")]
    Subspaces { subspaces: u64, points: u64 },
    #[error("subspace {subspace} has slot {slot} in dimension {dim}, which the {basis} basis does not have")]
    Slot {
        subspace: usize,
        dim: usize,
        slot: u8,
        basis: Basis,
    },
    #[error("subspace {subspace} (slots {slots:?}) appears twice in the point table")]
    RepeatedSubspace { subspace: usize, slots: Vec<u8> },
    #[error("subspace {subspace} has {bits} position bits, more than the {MAX_BITS} a position can have")]
    TooFine { subspace: usize, bits: u32 },
    #[error("subspace {subspace} claims {count} points, but it has room for 1 to {room}")]
    Count {
        subspace: usize,
        count: u64,
        room: u64,
    },
    #[error("subspace {subspace}'s point count is cut off or longer than {MAX_COUNT_LEN} bytes")]
    CountCode { subspace: usize },
    #[error("subspace {subspace} has Rice parameter {k}, more than its {bits} position bits")]
    RiceParameter { subspace: usize, k: u8, bits: u32 },
    #[error("the subspaces' point counts add up to more than the header's {points} points")]
    CountSum { points: u64 },
    #[error("the subspaces' point counts add up to {sum}, but the header says {points} points")]
    CountTotal { sum: u64, points: u64 },
    #[error("the point stream ends inside point {point}")]
    StreamEnds { point: usize },
    #[error("point {point} lies beyond its subspace {subspace} (positions below 2^{bits})")]
    Beyond {
        point: usize,
        subspace: usize,
        bits: u32,
    },
    #[error("the point stream has {extra} bits after its last point that are not zero padding")]
    StreamPadded { extra: u64 },
}

/// A point as the point set codes it: its subspace's slots (the first
/// `dim` used, the rest 0) and its packed position inside the subspace.
type Coded = ([u8; MAX_DIM], u64);

/// The slots and packed position of the point of these levels and indices
/// (one per dimension).
fn coded(level: &[u8], index: &[u32]) -> Coded {
    let (mut slots, mut packed, mut shift) = ([0u8; MAX_DIM], 0u64, 0);
    for (j, (&l, &i)) in level.iter().zip(index).enumerate() {
        let slot = slot_of(l, i);
        if slot_level(slot) >= 1 {
            packed |= (((i as u64) - 1) >> 1) << shift;
        }
        shift += slot_bits(slot);
        slots[j] = slot;
    }
    (slots, packed)
}

/// The levels and indices of the point of `slots` at `packed` (inverse of
/// [`coded`]), written into `level` and `index` (one per dimension).
fn place(slots: &[u8; MAX_DIM], mut packed: u64, level: &mut [u8], index: &mut [u32]) {
    for ((level, index), &slot) in level.iter_mut().zip(index.iter_mut()).zip(slots) {
        let bits = slot_bits(slot);
        *level = slot_level(slot) as u8;
        *index = match slot_level(slot) {
            0 => (slot == RIGHT) as u32,
            _ => 2 * (packed & ((1u64 << bits) - 1)) as u32 + 1,
        };
        packed >>= bits;
    }
}

fn total_bits(slots: &[u8]) -> u32 {
    slots
        .iter()
        .map(|&s| slot_bits(s) as u64)
        .sum::<u64>()
        .min(u32::MAX as u64) as u32
}

/// Bits a Rice code of parameter `k` takes for `gaps`.
fn rice_cost(gaps: &[u64], k: u32) -> u64 {
    gaps.iter().map(|&g| (g >> k) + 1 + k as u64).sum()
}

/// Appends bits, lowest first.
#[derive(Default)]
struct BitWriter {
    bytes: Vec<u8>,
    used: u32,
}

impl BitWriter {
    fn bit(&mut self, one: bool) {
        if self.used == 0 {
            self.bytes.push(0);
        }
        if one {
            *self.bytes.last_mut().expect("pushed") |= 1 << self.used;
        }
        self.used = (self.used + 1) % 8;
    }

    fn bits(&mut self, value: u64, count: u32) {
        for b in 0..count {
            self.bit(value >> b & 1 == 1);
        }
    }
}

struct BitReader<'a> {
    bytes: &'a [u8],
    at: u64,
}

impl BitReader<'_> {
    fn bit(&mut self) -> Option<bool> {
        let byte = *self.bytes.get((self.at / 8) as usize)?;
        let bit = byte >> (self.at % 8) & 1 == 1;
        self.at += 1;
        Some(bit)
    }
}

/// The point table and stream for `points`, and the order in which the
/// points are written (indices into `points`), which the surpluses follow.
pub(super) fn encode(points: &[GridPoint]) -> (Vec<u8>, Vec<usize>) {
    encode_coded(DIM, points.len(), |k| {
        coded(&points[k].level, &points[k].index)
    })
}

/// [`encode`] for a grid of any dimension: `dim` slots per table entry.
pub(super) fn encode_nd(grid: &NdGrid) -> (Vec<u8>, Vec<usize>) {
    let (dim, points) = (grid.dim(), grid.points());
    encode_coded(dim, points.len(), |k| {
        coded(&points[k].level[..dim], &points[k].index[..dim])
    })
}

/// The table and stream of the `n` points that `point(k)` codes, in
/// `dim` dimensions.
fn encode_coded(dim: usize, n: usize, point: impl Fn(usize) -> Coded) -> (Vec<u8>, Vec<usize>) {
    let mut groups: Vec<([u8; MAX_DIM], Vec<usize>)> = Vec::new();
    let mut group_of: HashMap<[u8; MAX_DIM], usize> = HashMap::new();
    for k in 0..n {
        let (slots, _) = point(k);
        let g = *group_of.entry(slots).or_insert_with(|| {
            groups.push((slots, Vec::new()));
            groups.len() - 1
        });
        groups[g].1.push(k);
    }
    let mut table = Vec::with_capacity(4 + (min_entry_len(dim) + 3) * groups.len() + 8);
    table.extend_from_slice(&(groups.len() as u32).to_le_bytes());
    let mut stream = BitWriter::default();
    let mut order = Vec::with_capacity(n);
    for (slots, members) in &mut groups {
        members.sort_by_key(|&k| point(k).1);
        let gaps: Vec<u64> = members
            .iter()
            .scan(None, |previous: &mut Option<u64>, &k| {
                let p = point(k).1;
                let gap = previous.map_or(p, |q| p - q - 1);
                *previous = Some(p);
                Some(gap)
            })
            .collect();
        let k = (0..=total_bits(&slots[..dim]))
            .min_by_key(|&k| rice_cost(&gaps, k))
            .expect("at least k = 0");
        table.extend_from_slice(&slots[..dim]);
        table.push(k as u8);
        let mut count = members.len() as u64;
        while count >= 0x80 {
            table.push(count as u8 | 0x80);
            count >>= 7;
        }
        table.push(count as u8);
        for gap in gaps {
            for _ in 0..gap >> k {
                stream.bit(true);
            }
            stream.bit(false);
            stream.bits(gap, k);
        }
        order.extend_from_slice(members);
    }
    table.extend_from_slice(&(stream.bytes.len() as u64).to_le_bytes());
    table.extend_from_slice(&stream.bytes);
    (table, order)
}

/// Reads a point table and stream of `points` points of `basis` from the
/// front of `bytes`; returns the points and the bytes left after them.
/// Allocates at most `points` points, which the caller has bounded by the
/// file's length.
pub(super) fn decode(
    basis: Basis,
    points: u64,
    bytes: &[u8],
) -> Result<(Vec<GridPoint>, &[u8]), PointSetError> {
    let mut decoded = Vec::with_capacity(points as usize);
    let rest = decode_coded(DIM, basis, points, bytes, |slots, packed| {
        let mut point = GridPoint {
            level: [0; DIM],
            index: [0; DIM],
        };
        place(slots, packed, &mut point.level, &mut point.index);
        decoded.push(point);
    })?;
    Ok((decoded, rest))
}

/// [`decode`] for a grid of `dim` dimensions (`dim` slots per table entry).
pub(super) fn decode_nd(
    dim: usize,
    basis: Basis,
    points: u64,
    bytes: &[u8],
) -> Result<(Vec<NdPoint>, &[u8]), PointSetError> {
    let mut decoded = Vec::with_capacity(points as usize);
    let rest = decode_coded(dim, basis, points, bytes, |slots, packed| {
        let mut point = NdPoint::default();
        place(
            slots,
            packed,
            &mut point.level[..dim],
            &mut point.index[..dim],
        );
        decoded.push(point);
    })?;
    Ok((decoded, rest))
}

/// Reads the table and stream of `points` points in `dim` dimensions,
/// handing each point's slots and position to `emit` in stream order.
fn decode_coded(
    dim: usize,
    basis: Basis,
    points: u64,
    bytes: &[u8],
    mut emit: impl FnMut(&[u8; MAX_DIM], u64),
) -> Result<&[u8], PointSetError> {
    let (count, rest) = take(bytes, 4, "the subspace count")?;
    let subspaces = u32::from_le_bytes(count.try_into().expect("4 bytes")) as u64;
    if subspaces > points {
        return Err(PointSetError::Subspaces { subspaces, points });
    }
    // Bounded by the file's length before anything is allocated.
    take(
        rest,
        subspaces as usize * min_entry_len(dim),
        "the subspace table",
    )?;
    let mut entries = Vec::with_capacity(subspaces as usize);
    let mut seen = HashMap::new();
    let mut sum = 0u64;
    let mut rest = rest;
    for s in 0..subspaces as usize {
        let (entry, after) = take(rest, dim + 1, "the subspace table")?;
        let (count, after) = leb128(after).ok_or(PointSetError::CountCode { subspace: s })?;
        rest = after;
        let mut slots = [0u8; MAX_DIM];
        slots[..dim].copy_from_slice(&entry[..dim]);
        for (dim, &slot) in slots[..dim].iter().enumerate() {
            let boundary = slot == LEFT || slot == RIGHT;
            if slot > RIGHT || (boundary && !basis.has_boundary_points()) {
                return Err(PointSetError::Slot {
                    subspace: s,
                    dim,
                    slot,
                    basis,
                });
            }
        }
        if seen.insert(slots, s).is_some() {
            return Err(PointSetError::RepeatedSubspace {
                subspace: s,
                slots: slots[..dim].to_vec(),
            });
        }
        let bits = total_bits(&slots[..dim]);
        if bits > MAX_BITS {
            return Err(PointSetError::TooFine { subspace: s, bits });
        }
        let k = entry[dim];
        if k as u32 > bits {
            return Err(PointSetError::RiceParameter {
                subspace: s,
                k,
                bits,
            });
        }
        let room = 1u64 << bits;
        if count == 0 || count > room {
            return Err(PointSetError::Count {
                subspace: s,
                count,
                room,
            });
        }
        sum = sum
            .checked_add(count)
            .filter(|&sum| sum <= points)
            .ok_or(PointSetError::CountSum { points })?;
        entries.push((slots, k as u32, count, bits));
    }
    if sum != points {
        return Err(PointSetError::CountTotal { sum, points });
    }
    let (length, rest) = take(rest, 8, "the point stream's length")?;
    let length = u64::from_le_bytes(length.try_into().expect("8 bytes"));
    let length = usize::try_from(length)
        .ok()
        .filter(|&l| l <= rest.len())
        .ok_or(PointSetError::Truncated("the point stream"))?;
    let (stream, rest) = rest.split_at(length);
    let mut reader = BitReader {
        bytes: stream,
        at: 0,
    };
    let mut decoded = 0usize;
    for (s, &(slots, k, count, bits)) in entries.iter().enumerate() {
        let mut previous: Option<u64> = None;
        for _ in 0..count {
            let point = decoded;
            let ends = PointSetError::StreamEnds { point };
            let beyond = PointSetError::Beyond {
                point,
                subspace: s,
                bits,
            };
            // Positions are below 2^bits <= 2^MAX_BITS: a gap's quotient past
            // this limit is refused before it could overflow.
            let limit = (1u64 << bits) >> k;
            let mut quotient = 0u64;
            while reader.bit().ok_or(ends.clone())? {
                quotient += 1;
                if quotient >= limit {
                    return Err(beyond);
                }
            }
            let mut low = 0u64;
            for b in 0..k {
                low |= (reader.bit().ok_or(ends.clone())? as u64) << b;
            }
            let gap = quotient << k | low;
            let p = match previous {
                None => Some(gap),
                Some(q) => q.checked_add(gap).and_then(|p| p.checked_add(1)),
            }
            .filter(|&p| p < 1u64 << bits)
            .ok_or(beyond)?;
            previous = Some(p);
            emit(&slots, p);
            decoded += 1;
        }
    }
    let total = 8 * stream.len() as u64;
    let extra = total - reader.at;
    let padding_is_zero = (reader.at..total).all(|_| reader.bit() == Some(false));
    if extra >= 8 || !padding_is_zero {
        return Err(PointSetError::StreamPadded { extra });
    }
    Ok(rest)
}

/// A LEB128 number of at most [`MAX_COUNT_LEN`] bytes and what follows
/// it, or `None` if it runs off the end or past that length.
fn leb128(bytes: &[u8]) -> Option<(u64, &[u8])> {
    let mut value = 0u64;
    for (n, &byte) in bytes.iter().enumerate().take(MAX_COUNT_LEN) {
        value |= ((byte & 0x7f) as u64) << (7 * n);
        if byte & 0x80 == 0 {
            return Some((value, &bytes[n + 1..]));
        }
    }
    None
}

fn take<'a>(
    bytes: &'a [u8],
    n: usize,
    what: &'static str,
) -> Result<(&'a [u8], &'a [u8]), PointSetError> {
    if bytes.len() < n {
        return Err(PointSetError::Truncated(what));
    }
    Ok(bytes.split_at(n))
}
