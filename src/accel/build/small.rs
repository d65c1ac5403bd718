//! Exact SAH splits of nodes of three or four references.
//!
//! A third of the sphere bench's binary nodes hold three or four triangles.
//! Binning them (8 buckets on three axes: 48 box stores to empty the
//! buckets, a bucket update per reference and axis, three sweeps) cost more
//! than looking at every way to split them: three partitions of three
//! references, seven of four, from six pairwise box unions. The search is
//! exact, so the chosen split is never worse by the SAH than the buckets'
//! (which see only axis-aligned bucket boundaries), and it is cheaper:
//! measured with callgrind on one single-threaded sphere build, 2 120 →
//! 2 069 M instructions, the same SAH cost to the printed digits (87.885;
//! Cornell box 16.4651, veach-bidir 21.7882) and the same closest hits.

use super::{Box4, Ref};
use crate::accel::MAX_LEAF;

// The enumeration below covers nodes of at most four references.
const _: () = assert!(MAX_LEAF == 4);

/// The cheapest split of `refs` (three or four references) into two
/// non-empty sides by the SAH: `(cost, left)`, where `cost` is the sum over
/// both sides of the half-area of the side's box times its triangle count
/// (a reference holds one to four, [`Ref::tris`]; the
/// quantity [`super::bins::best_bucket_split`] minimises) and bit `i` of
/// `left` is set when `refs[i]` goes to the left side. Ties go to the first
/// partition in a fixed order, so the choice is deterministic. `single[i]`
/// is the half-area of `refs[i]`'s box, which the caller's early-leaf test
/// has already computed.
pub(super) fn best_subset_split(refs: &[Ref], single: &[f32; MAX_LEAF]) -> (f32, u8) {
    let b = |i: usize| Box4 { min: refs[i].lo, max: refs[i].hi };
    // Triangle counts (a group holds up to four).
    let w = |i: usize| refs[i].tris() as f32;
    let area = |x: &Box4| x.half_area_nonempty();
    let (b0, b1, b2) = (b(0), b(1), b(2));
    let (u01, u02, u12) = (b0.union(&b1), b0.union(&b2), b1.union(&b2));
    let first_min = |cands: &[(f32, u8)]| {
        let mut best = cands[0];
        for &c in &cands[1..] {
            if c.0 < best.0 {
                best = c;
            }
        }
        best
    };
    match refs.len() {
        3 => {
            let (w0, w1, w2) = (w(0), w(1), w(2));
            first_min(&[
                (single[0] * w0 + (w1 + w2) * area(&u12), 0b001),
                (single[1] * w1 + (w0 + w2) * area(&u02), 0b010),
                (single[2] * w2 + (w0 + w1) * area(&u01), 0b100),
            ])
        }
        4 => {
            let b3 = b(3);
            let (w0, w1, w2, w3) = (w(0), w(1), w(2), w(3));
            let (u03, u13, u23) = (b0.union(&b3), b1.union(&b3), b2.union(&b3));
            first_min(&[
                (single[0] * w0 + (w1 + w2 + w3) * area(&u12.union(&b3)), 0b0001),
                (single[1] * w1 + (w0 + w2 + w3) * area(&u02.union(&b3)), 0b0010),
                (single[2] * w2 + (w0 + w1 + w3) * area(&u01.union(&b3)), 0b0100),
                (single[3] * w3 + (w0 + w1 + w2) * area(&u01.union(&b2)), 0b1000),
                ((w0 + w1) * area(&u01) + (w2 + w3) * area(&u23), 0b0011),
                ((w0 + w2) * area(&u02) + (w1 + w3) * area(&u13), 0b0101),
                ((w0 + w3) * area(&u03) + (w1 + w2) * area(&u12), 0b1001),
            ])
        }
        n => unreachable!("best_subset_split of {n} references"),
    }
}

/// Moves the references of `left` (a mask from [`best_subset_split`]) to
/// the front, each side in its original order; returns how many there are.
pub(super) fn reorder(refs: &mut [Ref], left: u8) -> usize {
    let mut sorted = [refs[0]; MAX_LEAF];
    let n = refs.len();
    let mut k = 0;
    for side in [true, false] {
        for (i, r) in refs.iter().enumerate() {
            if (left >> i & 1 != 0) == side {
                sorted[k] = *r;
                k += 1;
            }
        }
    }
    refs.copy_from_slice(&sorted[..n]);
    left.count_ones() as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::encode;
    use crate::accel::tests::Rng;
    use crate::math::Vec3;

    /// The SAH cost of the split `left` of `refs`, summed plainly.
    fn cost_of(refs: &[Ref], left: u8) -> f32 {
        let mut sides = [(Box4::EMPTY, 0.0f32); 2];
        for (i, r) in refs.iter().enumerate() {
            let s = &mut sides[(left >> i & 1) as usize];
            s.0 = s.0.union(&Box4 { min: r.lo, max: r.hi });
            s.1 += r.tris() as f32;
        }
        sides[1].1 * sides[1].0.half_area_nonempty() + sides[0].1 * sides[0].0.half_area_nonempty()
    }

    /// Against every partition into two non-empty sides: the reported cost
    /// is the least of them bit for bit (doubling is exact, so the
    /// enumeration's `2 (a + b)` equals `2 a + 2 b`), and it is the cost of
    /// the reported side; on random boxes, including equal and nested ones.
    #[test]
    fn subset_split_is_the_exact_sah_optimum() {
        let mut rng = Rng(0x005A_B5E7);
        for trial in 0..4000 {
            let n = 3 + trial % 2;
            let mut refs: Vec<Ref> = (0..n)
                .map(|i| {
                    let p = Vec3::new(rng.range(-4.0, 4.0), rng.range(-4.0, 4.0), rng.range(-4.0, 4.0));
                    let q = p + Vec3::new(rng.f(), rng.f(), rng.f()) * rng.range(0.0, 3.0);
                    // One to four triangles per reference.
                    let w = 1 + (rng.next_u64() % 4) as u32;
                    Ref { lo: p.extend(encode(i as u32)), hi: q.extend(Ref::weight(w)) }
                })
                .collect();
            if trial % 7 == 0 {
                refs[1] = Ref { lo: refs[0].lo.truncate().extend(encode(1)), hi: refs[0].hi };
            }
            let mut single = [0.0; MAX_LEAF];
            for (a, r) in single.iter_mut().zip(&refs) {
                *a = Box4 { min: r.lo, max: r.hi }.half_area_nonempty();
            }
            let (cost, left) = best_subset_split(&refs, &single);
            let all = (1u8..(1 << n) - 1).map(|m| cost_of(&refs, m));
            let least = all.fold(f32::INFINITY, f32::min);
            assert_eq!(cost.to_bits(), least.to_bits(), "trial {trial}");
            assert_eq!(cost_of(&refs, left).to_bits(), cost.to_bits(), "trial {trial}");
            assert!(left != 0 && left.count_ones() < n as u32);
        }
    }

    /// The left side comes first, both sides keep their order, nothing is
    /// lost.
    #[test]
    fn reorder_moves_the_left_side_first() {
        let refs: Vec<Ref> = (0..4u32)
            .map(|i| Ref { lo: Vec3::splat(i as f32).extend(encode(i)), hi: Vec3::splat(9.0).extend(Ref::weight(1)) })
            .collect();
        for left in 1u8..15 {
            let mut r = refs.clone();
            let k = reorder(&mut r, left);
            let ids: Vec<u32> = r.iter().map(Ref::id).collect();
            let want: Vec<u32> =
                (0..4).filter(|i| left >> i & 1 != 0).chain((0..4).filter(|i| left >> i & 1 == 0)).collect();
            assert_eq!((k, ids), (left.count_ones() as usize, want));
        }
    }
}
