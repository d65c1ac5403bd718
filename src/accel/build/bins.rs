//! Binning for the SAH: the centroid-to-bucket mapping of a node
//! ([`Binner`]), the bucket sets ([`Bins`]) and the sweeps that pick the
//! best bucket boundary ([`best_bucket_split`], [`best_pair_split`]).

use rayon::prelude::*;

use super::{Box4, Ref, BINS, PAR_BIN};
use crate::math::Vec4;
use glam::BVec4A;

/// Centroid-to-bucket mapping of one node; shared by binning and partitioning
/// so both agree exactly.
#[derive(Clone, Copy)]
pub(super) struct Binner {
    origin: Vec4,
    scale: Vec4,
    last: usize,
}

impl Binner {
    /// `nb` buckets over the centroid bounds `cb`.
    pub(super) fn new(cb: &Box4, nb: usize) -> Binner {
        let ext = cb.max - cb.min;
        // `nb / e` where `e > 0` and finite, else 0 (and 0 in `w`).
        let ok = ext.cmpgt(Vec4::ZERO) & ext.cmplt(Vec4::INFINITY) & BVec4A::new(true, true, true, false);
        Binner { origin: cb.min, scale: Vec4::select(ok, Vec4::splat(nb as f32) / ext, Vec4::ZERO), last: nb - 1 }
    }
    /// Buckets of centroid `c` on the three axes (the binner has `NB` buckets):
    /// `(f as usize).min(last)` per lane, with `f = (c - origin) * scale`
    /// clamped to `[0, last]` first (NaN gives 0: `max` returns its second
    /// operand), so the conversion is an exact truncation of a small
    /// non-negative float (one `cvttss2si` per lane, no range tests).
    #[inline(always)]
    pub(super) fn bins<const NB: usize>(&self, c: Vec4) -> [usize; 3] {
        debug_assert!(self.last == NB - 1 && NB.is_power_of_two());
        let f = ((c - self.origin) * self.scale).max(Vec4::ZERO).min(Vec4::splat((NB - 1) as f32));
        // SAFETY: every lane of `f` is in `[0, NB - 1]`: `max` returns its
        // second operand (0) for a NaN lane, and the clamp bounds the rest;
        // the truncations are therefore valid `i32`s. (Checked conversions
        // add a saturation and a NaN test per lane.)
        #[allow(unsafe_code)]
        let i = |x: f32| unsafe { x.to_int_unchecked::<i32>() } as usize & (NB - 1);
        [i(f.x), i(f.y), i(f.z)]
    }
    /// The bucket of `r` on `axis` alone, by the same operations as
    /// [`Binner::bins`] on that lane (so the same bucket), in scalar code:
    /// the one-axis binning of large nodes needs no other lane.
    #[inline(always)]
    fn bin_on<const NB: usize>(&self, axis: usize, r: &Ref) -> usize {
        let (lo, hi): (&[f32; 4], &[f32; 4]) = (r.lo.as_ref(), r.hi.as_ref());
        let (o, s): (&[f32; 4], &[f32; 4]) = (self.origin.as_ref(), self.scale.as_ref());
        let k = axis & 3;
        let c = lo[k] + hi[k];
        let f = ((c - o[k]) * s[k]).max(0.0).min((NB - 1) as f32);
        // SAFETY: `f` is in `[0, NB - 1]`: `f32::max` returns its other
        // operand for NaN, so `f` is never NaN, and the clamp bounds it; its
        // truncation is therefore a valid `i32`. (The checked `as` conversion
        // adds a saturation and a NaN test to every reference.)
        #[allow(unsafe_code)]
        let i = unsafe { f.to_int_unchecked::<i32>() };
        i as usize & (NB - 1)
    }
    /// Predicate "bucket of `c` on `axis` is below `bin`" (`1 <= bin <=
    /// last`) for [`super::partition`]: the same answer as comparing the bucket
    /// index (`(f as usize).min(last)`, with `f` finite since centroids and
    /// the scale of a split axis are), tested in SIMD on the float.
    pub(super) fn below(&self, axis: usize, bin: usize) -> impl Fn(Vec4) -> bool + '_ {
        debug_assert!(bin >= 1 && bin <= self.last);
        let limit = Vec4::splat(bin as f32);
        let bit = 1 << axis;
        move |c| ((c - self.origin) * self.scale).cmplt(limit).bitmask() & bit != 0
    }
    pub(super) fn is_degenerate(&self) -> bool {
        self.scale == Vec4::ZERO
    }
}

/// Bucket count for a node of `n` references.
pub(super) fn bin_count(n: usize) -> usize {
    if n <= 8 {
        8
    } else if n <= 24 {
        16
    } else {
        BINS
    }
}

/// Bucket boxes and triangle counts on `A` axes: all three (`A == 3`), or only
/// [`Bins::axis`] (`A == 1`).
struct Bins<const NB: usize, const A: usize> {
    boxes: [[Box4; NB]; A],
    counts: [[u32; NB]; A],
    /// The binned axis when `A == 1`.
    axis: usize,
}

impl<const NB: usize, const A: usize> Bins<NB, A> {
    /// Empty buckets, by value (the parallel binning's partial sets).
    #[allow(unsafe_code)]
    fn new(axis: usize) -> Self {
        let mut b = std::mem::MaybeUninit::uninit();
        Self::empty_in(&mut b, axis);
        // SAFETY: `empty_in` initialised every field.
        unsafe { b.assume_init() }
    }
    /// Empty buckets, written in place into `slot` one bucket at a time.
    /// The nested array expression `[[Box4::EMPTY; NB]; A]` compiled to
    /// one row built on the stack, copied `A` times and then once more into
    /// place, and returning the set by value adds one more copy: `memcpy`
    /// calls of up to 80 instructions each, per node, where straight stores
    /// take one instruction per vector.
    #[inline(always)]
    #[allow(unsafe_code)]
    fn empty_in(slot: &mut std::mem::MaybeUninit<Self>, axis: usize) -> &mut Self {
        debug_assert!(A == 3 || (A == 1 && axis < 3));
        let p = slot.as_mut_ptr();
        // SAFETY: `p` points at an (uninitialised) `Self`. Each field is
        // written through a raw place pointer (no reference to
        // uninitialised memory is made): the `NB * A` boxes of `boxes` (an
        // array of arrays is `NB * A` contiguous `Box4`s), the `NB * A`
        // counts of `counts`, and `axis`. Every field of this plain data is
        // then initialised, so `assume_init_mut` is sound.
        unsafe {
            let boxes = (&raw mut (*p).boxes).cast::<Box4>();
            for k in 0..NB * A {
                boxes.add(k).write(Box4::EMPTY);
            }
            let counts = (&raw mut (*p).counts).cast::<u32>();
            for k in 0..NB * A {
                counts.add(k).write(0);
            }
            (&raw mut (*p).axis).write(axis);
            slot.assume_init_mut()
        }
    }
    /// The axis of bucket set `slot`.
    #[inline(always)]
    fn axis_of(&self, slot: usize) -> usize {
        if A == 3 {
            slot
        } else {
            self.axis
        }
    }
    /// Adds `r` (of `w` triangles) to bucket `i` of bucket set `slot`.
    #[inline(always)]
    fn put(&mut self, slot: usize, i: usize, r: &Ref, w: u32) {
        let bx = &mut self.boxes[slot][i];
        bx.min = bx.min.min(r.lo);
        bx.max = bx.max.max(r.hi);
        self.counts[slot][i] += w;
    }
    /// Adds `r` to its buckets.
    #[inline(always)]
    fn add_one(&mut self, r: &Ref, binner: &Binner) {
        let w = r.tris();
        if A == 1 {
            self.put(0, binner.bin_on::<NB>(self.axis, r), r, w);
        } else {
            let b = binner.bins::<NB>(r.centroid());
            for (slot, &i) in b.iter().enumerate().take(A) {
                self.put(slot, i, r, w);
            }
        }
    }
    fn add(&mut self, refs: &[Ref], binner: &Binner) {
        if refs.len() < 4 * NB {
            for r in refs {
                self.add_one(r, binner);
            }
            return;
        }
        // Neighbouring references mostly fall into the same buckets; two
        // bucket sets (merged exactly at the end) halve the chains of
        // dependent updates.
        let mut storage = std::mem::MaybeUninit::uninit();
        let other = Self::empty_in(&mut storage, self.axis);
        let mut pairs = refs.chunks_exact(2);
        for p in &mut pairs {
            self.add_one(&p[0], binner);
            other.add_one(&p[1], binner);
        }
        for r in pairs.remainder() {
            self.add_one(r, binner);
        }
        self.merge_from(other);
    }
    fn merge_from(&mut self, o: &Self) {
        for slot in 0..A {
            for i in 0..NB {
                self.boxes[slot][i] = self.boxes[slot][i].union(&o.boxes[slot][i]);
                self.counts[slot][i] += o.counts[slot][i];
            }
        }
    }
}

/// Best SAH bucket boundary with `NB` buckets on all three axes (`A == 3`)
/// or on `axis` alone (`A == 1`):
/// `(area-weighted cost, axis, bin, triangles below it)`, or `None` when no
/// boundary has references on both sides. The costs count triangles (a
/// group of triangles its count, see [`super::grow_group`]).
///
/// The sweep visits only the occupied buckets, found as the set bits of a
/// mask: the boundaries between two neighbouring occupied buckets all split
/// the references the same way and have bit-identical costs (min/max unions
/// are exact), so the first of them, which a sweep over all boundaries would
/// keep, is the one reported.
pub(super) fn best_bucket_split<const NB: usize, const A: usize>(
    refs: &[Ref],
    binner: &Binner,
    axis: usize,
) -> Option<(f32, usize, usize, u32)> {
    // Filled in place (a `Bins` is kilobytes: moving it costs a memcpy).
    let mut storage = std::mem::MaybeUninit::uninit();
    let bins = Bins::<NB, A>::empty_in(&mut storage, axis);
    if refs.len() >= PAR_BIN {
        *bins = refs
            .par_chunks(PAR_BIN)
            .map(|c| {
                let mut b = Bins::<NB, A>::new(axis);
                b.add(c, binner);
                b
            })
            .reduce(
                || Bins::new(axis),
                |mut a, b| {
                    a.merge_from(&b);
                    a
                },
            );
    } else {
        bins.add(refs, binner);
    }
    let mut best: Option<(f32, usize, usize, u32)> = None;
    for slot in 0..A {
        let axis = bins.axis_of(slot);
        if binner.scale[axis] == 0.0 {
            continue;
        }
        let (boxes, counts) = (&bins.boxes[slot], &bins.counts[slot]);
        // Bit `i`: bucket `i` is occupied. The boundaries are those above
        // each occupied bucket but the highest.
        let occupied = occupied_mask(counts);
        let lowest = occupied.trailing_zeros() as usize;
        let upper = occupied & occupied.wrapping_sub(1);
        // Right-to-left sweep: `right_cost[i]`, the cost contribution of
        // the upper side of the boundary below occupied bucket `i`.
        let mut right_cost = [0.0f32; NB];
        let (mut rb, mut rn) = (Box4::EMPTY, 0u32);
        let mut m = upper;
        while m != 0 {
            let i = (u32::BITS - 1 - m.leading_zeros()) as usize;
            rb = rb.union(&boxes[i]);
            rn += counts[i];
            right_cost[i] = rb.half_area_nonempty() * rn as f32;
            m ^= 1 << i;
        }
        // Left-to-right: bucket `i` and those below it on the lower side,
        // `next` (the next occupied one) and those above on the upper side.
        let (mut lb, mut ln) = (Box4::EMPTY, 0u32);
        let (mut i, mut m) = (lowest, upper);
        while m != 0 {
            let next = m.trailing_zeros() as usize;
            lb = lb.union(&boxes[i]);
            ln += counts[i];
            let cost = lb.half_area_nonempty() * ln as f32 + right_cost[next];
            if best.is_none_or(|(c, ..)| cost < c) {
                best = Some((cost, axis, i + 1, ln));
            }
            i = next;
            m &= m - 1;
        }
    }
    best
}

// The occupied buckets of a set are the bits of a `u32`.
const _: () = assert!(BINS <= 32);

/// Bit `i` set when `counts[i] != 0` (`NB <= 32`, a multiple of 4): one
/// SIMD conversion and comparison per four buckets (a count converts to a
/// float that is 0 only when the count is).
#[inline(always)]
fn occupied_mask<const NB: usize>(counts: &[u32; NB]) -> u32 {
    let mut m = 0;
    for (q, c) in counts.chunks_exact(4).enumerate() {
        let v = Vec4::new(c[0] as i32 as f32, c[1] as i32 as f32, c[2] as i32 as f32, c[3] as i32 as f32);
        m |= v.cmpne(Vec4::ZERO).bitmask() << (4 * q);
    }
    m
}

/// [`best_bucket_split`] for two references (8 buckets), without the
/// buckets: any boundary between them gives the cost `A(first) w(first) +
/// A(second) w(second)` for their triangle counts `w` (the same on every
/// axis: `+` commutes), so the first axis on which they fall into
/// different buckets wins, at the boundary above the lower one.
pub(super) fn best_pair_split(refs: &[Ref], binner: &Binner) -> Option<(f32, usize, usize, u32)> {
    let [a, b] = refs else { unreachable!("two references") };
    let (ba, bb) = (binner.bins::<8>(a.centroid()), binner.bins::<8>(b.centroid()));
    let axis = (0..3).find(|&k| ba[k] != bb[k])?;
    let (lo, hi) = if ba[axis] < bb[axis] { (a, b) } else { (b, a) };
    // The general sweep's `area × count`.
    let cost = |r: &Ref| r.half_area() * r.tris() as f32;
    Some((cost(lo) + cost(hi), axis, ba[axis].min(bb[axis]) + 1, lo.tris()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::encode;
    use crate::math::Vec3;

    use crate::accel::tests::Rng;

    /// A finite float: uniform in `[-1, 1)` scaled by a random power of two
    /// from `2^-100` to `2^99`.
    fn finite(rng: &mut Rng) -> f32 {
        let x = rng.range(-1.0, 1.0) * 2f32.powi((rng.next_u64() % 200) as i32 - 100);
        if x.is_finite() {
            x
        } else {
            0.0
        }
    }

    /// The bucket by the definition, `(f as usize).min(last)`, with Rust's
    /// checked (saturating, NaN to 0) conversion of the unclamped `f`: it
    /// does not share the clamp that the fast paths rely on.
    fn reference(binner: &Binner, c: Vec4, k: usize, nb: usize) -> usize {
        let f = (c[k] - binner.origin[k]) * binner.scale[k];
        (f as usize).min(nb - 1)
    }

    fn check<const NB: usize>(rng: &mut Rng) {
        for _ in 0..4000 {
            // Centroid bounds of every shape: ordinary, tiny, huge, flat
            // (a zero extent gives a zero scale on that axis).
            let (a, b) =
                (Vec3::new(finite(rng), finite(rng), finite(rng)), Vec3::new(finite(rng), finite(rng), finite(rng)));
            let mut cb = Box4 { min: a.min(b).extend(0.0), max: a.max(b).extend(0.0) };
            if rng.next_u64().is_multiple_of(4) {
                cb.max.y = cb.min.y;
            }
            let binner = Binner::new(&cb, NB);
            for _ in 0..8 {
                // References inside the bounds, on them, and far outside.
                let mut p = |k: usize| match rng.next_u64() % 4 {
                    0 => cb.min[k],
                    1 => cb.max[k],
                    2 => cb.min[k] + (cb.max[k] - cb.min[k]) * rng.f(),
                    _ => finite(rng),
                };
                let (lo, hi) = (Vec3::new(p(0), p(1), p(2)), Vec3::new(p(0), p(1), p(2)));
                let r = Ref { lo: lo.min(hi).extend(encode(7)), hi: lo.max(hi).extend(0.0) };
                let c = r.centroid();
                let lanes = binner.bins::<NB>(c);
                for (k, &lane) in lanes.iter().enumerate() {
                    let want = reference(&binner, c, k, NB);
                    assert_eq!(lane, want, "three-lane bucket, axis {k}, centroid {c:?}, binner {:?}", binner.origin);
                    assert_eq!(binner.bin_on::<NB>(k, &r), want, "one-axis bucket, axis {k}, centroid {c:?}");
                    if binner.scale[k] != 0.0 {
                        for bin in 1..NB {
                            assert_eq!(binner.below(k, bin)(c), want < bin, "partition test, axis {k}, bin {bin}");
                        }
                    }
                }
            }
        }
    }

    /// The unchecked truncations in `Binner::bins` and `Binner::bin_on` give
    /// the buckets of the checked definition, and the partition's
    /// predicate agrees with them, for centroids inside, on and far outside
    /// the binned bounds, flat axes included.
    #[test]
    fn bucket_indices_match_the_checked_definition() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        check::<8>(&mut rng);
        check::<16>(&mut rng);
        check::<32>(&mut rng);
    }
}
