//! Unit tests of the BVH: structure, degenerate input, determinism and
//! watertightness on closed meshes.

use super::build::MAX_DEPTH;
use super::*;
use crate::geometry::intersect_triangle;

/// Small deterministic generator (SplitMix64); the build's own tests use it
/// too.
pub(super) struct Rng(pub(super) u64);

impl Rng {
    pub(super) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub(super) fn f(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    /// Uniform in `[lo, hi)`.
    pub(super) fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f()
    }
    fn vec(&mut self, lo: f32, hi: f32) -> Vec3 {
        Vec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }
    /// Uniform direction.
    fn dir(&mut self) -> Vec3 {
        loop {
            let v = self.vec(-1.0, 1.0);
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

fn soup(rng: &mut Rng, n: usize, extent: f32, size: f32) -> Vec<[Vec3; 3]> {
    (0..n)
        .map(|_| {
            let c = rng.vec(-extent, extent);
            [c + rng.vec(-size, size), c + rng.vec(-size, size), c + rng.vec(-size, size)]
        })
        .collect()
}

fn brute_closest(tris: &[[Vec3; 3]], ray: &Ray, t_max: f32) -> Option<(f32, u32)> {
    let mut best: Option<(f32, u32)> = None;
    for (i, t) in tris.iter().enumerate() {
        if let Some((th, ..)) = intersect_triangle(ray, t_max, t[0], t[1], t[2]) {
            if best.is_none_or(|(bt, _)| th < bt) {
                best = Some((th, i as u32));
            }
        }
    }
    best
}

/// Checks the tree invariants; returns the maximum leaf depth.
fn validate(bvh: &Bvh, input: &[[Vec3; 3]]) -> usize {
    let mut seen = vec![false; bvh.len()];
    let mut max_depth = 0;
    let mut reached = 0;
    let mut stack = vec![(0usize, 0usize)];
    let contains = |n: &Node, p: Vec3| (0..3).all(|a| n.min()[a] <= p[a] && p[a] <= n.max()[a]);
    while let Some((i, depth)) = stack.pop() {
        let n = &bvh.nodes[i];
        reached += 1;
        max_depth = max_depth.max(depth);
        if n.count() == 0 {
            let (a, b) = (i + 1, n.offset() as usize);
            assert!(a < b && b < bvh.nodes.len(), "children of {i} out of order");
            for c in [a, b] {
                let cn = &bvh.nodes[c];
                assert!(contains(n, cn.min()) && contains(n, cn.max()));
                stack.push((c, depth + 1));
            }
        } else {
            assert!(n.count() <= MAX_LEAF);
            for k in n.offset() as usize..n.offset() as usize + n.count() {
                assert!(!seen[k], "triangle slot {k} in two leaves");
                seen[k] = true;
                assert_eq!(bvh.tris[k], input[bvh.prims[k] as usize]);
                for v in bvh.tris[k] {
                    assert!(contains(n, v), "leaf {i} does not bound its triangle");
                }
            }
        }
    }
    assert!(seen.iter().all(|&s| s), "triangle not referenced by any leaf");
    // The node count does not include the unused slots the root's split
    // can leave (see `build::build_children_par`).
    assert_eq!(reached, bvh.node_count(), "nodes reached from the root");
    max_depth
}

#[test]
fn traversal_stack_pops_what_it_pushed_up_to_capacity() {
    let mut st = TraversalStack::<u32>::new();
    for i in 0..WIDE_STACK as u32 {
        st.push(i);
    }
    for i in (0..WIDE_STACK as u32).rev() {
        assert_eq!(st.pop(), Some(i));
    }
    assert_eq!(st.pop(), None);
    st.push(7);
    assert_eq!(st.pop(), Some(7));
    assert_eq!(st.pop(), None);
}

#[test]
#[should_panic]
fn traversal_stack_overflow_panics() {
    let mut st = TraversalStack::<u32>::new();
    for i in 0..=WIDE_STACK as u32 {
        st.push(i);
    }
}

#[test]
fn node_is_32_bytes_and_bvh_is_shareable() {
    assert_eq!(std::mem::size_of::<Node>(), 32);
    fn assert_traits<T: Send + Sync + Clone + std::fmt::Debug>() {}
    assert_traits::<Bvh>();
    let bvh = Bvh::build(&[[Vec3::ZERO, Vec3::X, Vec3::Y]]);
    let s = format!("{bvh:?}");
    assert!(s.contains("triangles: 1"), "{s}");
    assert_eq!(bvh.clone().len(), 1);
}

#[test]
fn empty_input() {
    let bvh = Bvh::build(&[]);
    assert!(bvh.is_empty() && bvh.node_count() == 0);
    assert_eq!(bvh.len(), 0);
    assert_eq!(bvh.bounds(), Aabb::EMPTY);
    let r = Ray::new(Vec3::ZERO, Vec3::X);
    assert!(bvh.intersect(&r, f32::INFINITY).is_none());
    assert!(!bvh.occluded(&r, f32::INFINITY));
}

#[test]
fn non_finite_triangles_are_skipped() {
    let nan = Vec3::new(f32::NAN, 0.0, 0.0);
    let inf = Vec3::new(0.0, f32::INFINITY, 0.0);
    let good = [Vec3::new(-1.0, -1.0, 2.0), Vec3::new(1.0, -1.0, 2.0), Vec3::new(0.0, 1.0, 2.0)];
    let tris = vec![[nan, Vec3::X, Vec3::Y], [Vec3::ZERO, inf, Vec3::Y], good, [nan, nan, nan]];
    let bvh = Bvh::build(&tris);
    assert_eq!(bvh.len(), 1);
    assert_eq!(bvh.bounds(), Aabb { min: Vec3::new(-1.0, -1.0, 2.0), max: Vec3::new(1.0, 1.0, 2.0) });
    let h = bvh.intersect(&Ray::new(Vec3::ZERO, Vec3::Z), f32::INFINITY).unwrap();
    assert_eq!(h.prim, 2);
    assert!((h.t - 2.0).abs() < 1e-6);
    assert!(Bvh::build(&[[nan, nan, nan]]).is_empty());
}

#[test]
fn coincident_centroids_and_zero_area() {
    // 1000 copies of one triangle plus nested triangles sharing a centroid.
    let mut tris = vec![[Vec3::new(-1.0, -1.0, 1.0), Vec3::new(1.0, -1.0, 1.0), Vec3::new(0.0, 2.0, 1.0)]; 1000];
    for k in 1..200 {
        let s = k as f32 * 0.01;
        tris.push([Vec3::new(-s, -s, 1.0), Vec3::new(s, -s, 1.0), Vec3::new(0.0, 2.0 * s, 1.0)]);
    }
    // Zero-area: points and segments.
    tris.push([Vec3::splat(0.5); 3]);
    tris.push([Vec3::ZERO, Vec3::X, Vec3::X * 2.0]);
    let bvh = Bvh::build(&tris);
    let depth = validate(&bvh, &tris);
    assert!(depth < STACK_SIZE);
    let h = bvh.intersect(&Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z), f32::INFINITY).unwrap();
    assert!((h.t - 2.0).abs() < 1e-6);
    assert!(bvh.occluded(&Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z), 2.5));
    assert!(!bvh.occluded(&Ray::new(Vec3::new(0.0, 0.0, -1.0), Vec3::Z), 1.5));
    // All triangles identical and degenerate.
    let pts = vec![[Vec3::ONE; 3]; 100];
    let bvh = Bvh::build(&pts);
    validate(&bvh, &pts);
    assert!(bvh.intersect(&Ray::new(Vec3::ZERO, Vec3::ONE), f32::INFINITY).is_none());
}

#[test]
fn huge_and_pathological_coordinates_do_not_panic() {
    let big = 3e38f32;
    let tris = vec![
        [Vec3::splat(-big), Vec3::splat(big), Vec3::new(big, -big, 0.0)],
        [Vec3::ZERO, Vec3::X, Vec3::Y],
        [Vec3::splat(f32::MAX), Vec3::splat(-f32::MAX), Vec3::ZERO],
    ];
    let bvh = Bvh::build(&tris);
    validate(&bvh, &tris);
    let _ = bvh.intersect(&Ray::new(Vec3::new(0.2, 0.2, -1.0), Vec3::Z), f32::INFINITY);
    // Exponentially spaced triangles: SAH would build a deep list-like tree.
    let mut tris = Vec::new();
    for i in 0..3000 {
        let x = 1.5f32.powi(i % 200) * if i % 2 == 0 { 1.0 } else { -1.0 };
        let x = if x.is_finite() { x } else { 1e30 };
        tris.push([Vec3::new(x, 0.0, 0.0), Vec3::new(x, 1.0, 0.0), Vec3::new(x, 0.0, 1.0)]);
    }
    let bvh = Bvh::build(&tris);
    let depth = validate(&bvh, &tris);
    assert!(depth <= MAX_DEPTH, "depth {depth}");
    let r = Ray::new(Vec3::new(-2e30, 0.25, 0.25), Vec3::X);
    let h = bvh.intersect(&r, f32::INFINITY).unwrap();
    assert_eq!(h.t, brute_closest(&tris, &r, f32::INFINITY).unwrap().0);
}

#[test]
fn matches_brute_force_on_a_large_soup() {
    let mut rng = Rng(7);
    let tris = soup(&mut rng, 20_000, 10.0, 0.5);
    let bvh = Bvh::build(&tris);
    validate(&bvh, &tris);
    for k in 0..2000 {
        let o = rng.vec(-12.0, 12.0);
        let d = if k % 10 == 0 { [Vec3::X, -Vec3::Y, Vec3::Z][k % 3] } else { rng.dir() };
        let t_max = if k % 2 == 0 { f32::INFINITY } else { rng.range(0.0, 20.0) };
        let r = Ray::new(o, d);
        let got = bvh.intersect(&r, t_max);
        let want = brute_closest(&tris, &r, t_max);
        assert_eq!(got.map(|h| h.t), want.map(|w| w.0), "ray {k}");
        if let (Some(g), Some(w)) = (got, want) {
            let t = &tris[g.prim as usize];
            let again = intersect_triangle(&r, t_max, t[0], t[1], t[2]).unwrap();
            assert_eq!((again.0, again.1, again.2), (g.t, g.b1, g.b2));
            assert!(g.prim == w.1 || again.0 == w.0);
        }
        assert_eq!(bvh.occluded(&r, t_max), want.is_some(), "ray {k}");
    }
}

/// A tree large enough for the huge-page mappings (`pages`), with invalid
/// triangles among the parallel build's references: same answers as brute
/// force, and the triangles keep their input indices.
#[test]
fn large_tree_in_mapped_pages_matches_brute_force() {
    let mut rng = Rng(29);
    let mut tris = soup(&mut rng, 150_000, 10.0, 0.2);
    let nan = Vec3::new(f32::NAN, 0.0, 0.0);
    for k in (0..tris.len()).step_by(997) {
        tris[k][k % 3] = if k % 2 == 0 { nan } else { Vec3::splat(f32::INFINITY) };
    }
    let valid: Vec<[Vec3; 3]> =
        tris.iter().map(|t| if t.iter().all(|v| v.is_finite()) { *t } else { [Vec3::ZERO; 3] }).collect();
    let bvh = Bvh::build(&tris);
    #[cfg(target_os = "linux")]
    assert!(bvh.leaves.blocks.is_mapped(), "{} blocks", bvh.leaves.blocks.len());
    assert_eq!(bvh.len(), tris.len() - tris.len().div_ceil(997));
    validate(&bvh, &tris);
    for k in 0..300 {
        let r = Ray::new(rng.vec(-12.0, 12.0), rng.dir());
        let got = bvh.intersect(&r, f32::INFINITY);
        let want = brute_closest(&valid, &r, f32::INFINITY);
        assert_eq!(got.map(|h| h.t), want.map(|w| w.0), "ray {k}");
        if let Some(g) = got {
            let t = &tris[g.prim as usize];
            assert_eq!(intersect_triangle(&r, f32::INFINITY, t[0], t[1], t[2]).map(|h| h.0), Some(g.t));
        }
        assert_eq!(bvh.occluded(&r, f32::INFINITY), want.is_some(), "ray {k}");
    }
}

#[test]
fn build_is_deterministic_across_thread_counts() {
    let mut rng = Rng(11);
    let mut tris = soup(&mut rng, 60_000, 20.0, 0.3);
    // Clustered part too, so both SAH and parallel binning paths are used.
    tris.extend(soup(&mut rng, 40_000, 0.5, 0.01));
    let with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| Bvh::build(&tris))
    };
    let a = with(1);
    for threads in [2, 3] {
        let b = with(threads);
        assert_eq!(a.prims, b.prims);
        assert!(a.nodes == b.nodes, "nodes differ with {threads} threads");
        assert_eq!(a.sah_cost().to_bits(), b.sah_cost().to_bits(), "SAH with {threads} threads");
    }
    // The SAH summed up the recursion is the one-pass sum over the nodes,
    // but for the order of the additions: f64 sums of some 10^5 f32 terms
    // differ by about 10^5 f64 ulps (1e-11 relative), so once rounded to
    // f32 the two are equal or neighbours, at most one f32 ulp apart.
    let one_pass = super::build::sah_cost(&a.nodes);
    assert!((a.sah_cost() - one_pass).abs() <= f32::EPSILON * one_pass, "{} against {one_pass}", a.sah_cost());
    validate(&a, &tris);
    // The root's second child was placed after the most slots its first
    // child could use (so zeros lie between).
    assert!(a.nodes.len() > a.node_count(), "{} slots, {} nodes", a.nodes.len(), a.node_count());
}

/// A mesh stored as quads (two consecutive triangles sharing an edge),
/// above the size from which the builder pairs them (`build::grow_group`),
/// with a non-finite triangle inside a quad: the tree bounds and finds
/// every valid triangle once, hits as brute force does, and does not
/// depend on the thread count. Groups do form: the same triangles with a
/// non-finite one after each (which no group spans) give a tree of more
/// nodes. (`build::tests` checks the grouping itself.)
#[test]
fn paired_quads_build_a_valid_tree() {
    let (pos, idx) = uv_sphere(96, 48, 1.0);
    let mut tris: Vec<[Vec3; 3]> = idx.iter().map(|t| t.map(|i| pos[i as usize])).collect();
    let n = tris.len();
    assert!(n >= 9000);
    tris[4001] = [Vec3::splat(f32::INFINITY); 3];
    let with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| Bvh::build(&tris))
    };
    let a = with(1);
    assert_eq!(a.len(), n - 1);
    validate(&a, &tris);
    let apart: Vec<[Vec3; 3]> = tris.iter().flat_map(|t| [*t, [Vec3::splat(f32::NAN); 3]]).collect();
    let ungrouped = Bvh::build(&apart);
    assert_eq!(ungrouped.len(), n - 1);
    assert!(a.node_count() < ungrouped.node_count(), "{} against {} nodes", a.node_count(), ungrouped.node_count());
    for threads in [2, 3] {
        let b = with(threads);
        assert_eq!(a.prims, b.prims);
        assert!(a.nodes == b.nodes, "nodes differ with {threads} threads");
    }
    let mut rng = Rng(31);
    for k in 0..2000 {
        let r = Ray::new(rng.vec(-2.0, 2.0), rng.dir());
        let t_max = if k % 2 == 0 { f32::INFINITY } else { rng.range(0.0, 3.0) };
        let want = brute_closest(&tris, &r, t_max);
        assert_eq!(a.intersect(&r, t_max).map(|h| h.t), want.map(|b| b.0), "ray {k}");
        assert_eq!(a.occluded(&r, t_max), want.is_some(), "ray {k}");
    }
}

/// A hit's exact bits, for bit-for-bit comparisons.
fn hit_bits(h: Option<Hit>) -> Option<(u32, u32, u32, u32)> {
    h.map(|h| (h.prim, h.t.to_bits(), h.b1.to_bits(), h.b2.to_bits()))
}

/// A random indexed mesh of `n` triangles over `n / 2` shared vertices (so
/// leaves gather vertices from far apart), with a few triangles whose index
/// is out of range and a vertex that is not finite.
fn random_mesh(rng: &mut Rng, n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let nv = n / 2 + 3;
    let mut pos: Vec<Vec3> = (0..nv).map(|_| rng.vec(-10.0, 10.0)).collect();
    pos[7] = Vec3::new(f32::NAN, 0.0, 1.0);
    let mut idx: Vec<[u32; 3]> = (0..n)
        .map(|_| {
            let a = (rng.next_u64() % nv as u64) as u32;
            // Neighbouring vertices, mostly: small triangles.
            let near = |rng: &mut Rng| ((a as u64 + 1 + rng.next_u64() % 5) % nv as u64) as u32;
            [a, near(rng), near(rng)]
        })
        .collect();
    // Small triangles need nearby vertices: place vertex k + j close to k.
    for k in (0..nv).step_by(6) {
        let c = pos[k];
        for j in 1..6 {
            if k + j < nv && k + j != 7 {
                pos[k + j] = c + rng.vec(-0.5, 0.5);
            }
        }
    }
    for k in [3, n / 3, n - 1] {
        idx[k][1] = nv as u32 + 5;
    }
    (pos, idx)
}

#[test]
fn indexed_layouts_match_the_soup_build_bit_for_bit() {
    let mut rng = Rng(21);
    // Below and above the parallel-build threshold.
    for n in [3_000, 40_000] {
        let (pos, idx) = random_mesh(&mut rng, n);
        // The soup of the same triangles, with the out-of-range ones made
        // non-finite so both skip the same triangles and keep indices.
        let soup: Vec<[Vec3; 3]> =
            idx.iter().map(|t| t.map(|i| pos.get(i as usize).copied().unwrap_or(Vec3::splat(f32::NAN)))).collect();
        let base = Bvh::build(&soup);
        let expected = soup.iter().filter(|t| t.iter().all(|v| v.is_finite())).count();
        assert!(expected < n, "the mesh has invalid triangles");
        assert_eq!(base.len(), expected);
        for layout in [LeafLayout::Vertices, LeafLayout::Indexed] {
            let bvh = Bvh::build_indexed(&pos, &idx, layout);
            assert_eq!(bvh.layout(), layout);
            assert_eq!(bvh.len(), expected);
            assert_eq!(bvh.prims, base.prims, "{layout:?}: the same tree");
            assert!(bvh.nodes == base.nodes, "{layout:?}: the same tree");
            validate(&bvh, &soup);
            for k in 0..3000 {
                let r = Ray::new(rng.vec(-12.0, 12.0), rng.dir());
                let t_max = if k % 2 == 0 { f32::INFINITY } else { rng.range(0.0, 20.0) };
                let want = base.intersect(&r, t_max);
                assert_eq!(hit_bits(bvh.intersect(&r, t_max)), hit_bits(want), "{layout:?} ray {k}");
                assert_eq!(bvh.occluded(&r, t_max), base.occluded(&r, t_max), "{layout:?} ray {k}");
                // Filtered queries: reject every other triangle.
                let odd = |h: &Hit| h.prim % 2 == 1;
                assert_eq!(
                    hit_bits(bvh.intersect_filtered(&r, t_max, odd)),
                    hit_bits(base.intersect_filtered(&r, t_max, odd)),
                    "{layout:?} ray {k}"
                );
                assert_eq!(bvh.occluded_filtered(&r, t_max, odd), base.occluded_filtered(&r, t_max, odd));
                if k % 10 == 0 {
                    let brute = brute_closest(&soup, &r, t_max);
                    assert_eq!(want.map(|h| h.t), brute.map(|b| b.0), "ray {k} against brute force");
                }
            }
        }
    }
}

#[test]
fn indexed_layout_holds_less_memory() {
    let (pos, idx) = uv_sphere(256, 128, 1.0);
    let fast = Bvh::build_indexed(&pos, &idx, LeafLayout::Vertices);
    let compact = Bvh::build_indexed(&pos, &idx, LeafLayout::Indexed);
    let per_tri = |b: &Bvh| b.memory_bytes() as f64 / idx.len() as f64;
    // Blocks of 64 instead of 160 bytes (24 bytes per triangle less in full
    // blocks), and 12 bytes per vertex (half a vertex per triangle): at
    // least 15 bytes per triangle less (58.2 against 40.5 when written).
    assert!(per_tri(&compact) + 15.0 < per_tri(&fast), "{} against {}", per_tri(&compact), per_tri(&fast));
    // With the caller's index buffer (12 bytes per triangle), within the
    // 64 bytes per triangle of the memory target.
    assert!(per_tri(&compact) + 12.0 <= 64.0, "{} bytes per triangle", per_tri(&compact));
    let empty = Bvh::build_indexed(&pos, &[], LeafLayout::Indexed);
    assert!(empty.is_empty() && empty.memory_bytes() == 0);
    assert!(empty.intersect(&Ray::new(Vec3::ZERO, Vec3::X), f32::INFINITY).is_none());
}

/// Indexed UV sphere of radius `r` (shared vertices are bit-identical).
fn uv_sphere(nu: usize, nv: usize, r: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut pos = vec![Vec3::new(0.0, 0.0, r)];
    for j in 1..nv {
        let th = std::f32::consts::PI * j as f32 / nv as f32;
        for i in 0..nu {
            let ph = std::f32::consts::TAU * i as f32 / nu as f32;
            pos.push(r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
        }
    }
    pos.push(Vec3::new(0.0, 0.0, -r));
    let ring = |j: usize, i: usize| (1 + (j - 1) * nu + i % nu) as u32;
    let south = (pos.len() - 1) as u32;
    let mut idx = Vec::new();
    for i in 0..nu {
        idx.push([0, ring(1, i), ring(1, i + 1)]);
        idx.push([south, ring(nv - 1, i + 1), ring(nv - 1, i)]);
    }
    for j in 1..nv - 1 {
        for i in 0..nu {
            idx.push([ring(j, i), ring(j + 1, i), ring(j + 1, i + 1)]);
            idx.push([ring(j, i), ring(j + 1, i + 1), ring(j, i + 1)]);
        }
    }
    (pos, idx)
}

/// Indexed cube `[-1, 1]^3` with an `n x n` grid per face; vertices come from
/// integer lattice points so shared edges are bit-identical.
fn grid_cube(n: i32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut pos = Vec::new();
    let mut map = std::collections::HashMap::new();
    let mut vid = |p: [i32; 3]| {
        *map.entry(p).or_insert_with(|| {
            pos.push(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) * (2.0 / n as f32) - Vec3::ONE);
            (pos.len() - 1) as u32
        })
    };
    let mut idx = Vec::new();
    for axis in 0..3 {
        for side in [0, n] {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for a in 0..n {
                for b in 0..n {
                    let corner = |da: i32, db: i32| {
                        let mut p = [0; 3];
                        p[axis] = side;
                        p[u] = a + da;
                        p[v] = b + db;
                        p
                    };
                    let (p00, p10, p11, p01) = (corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1));
                    let (i00, i10, i11, i01) = (vid(p00), vid(p10), vid(p11), vid(p01));
                    // Alternate the diagonal so both orientations are exercised.
                    if (a + b) % 2 == 0 {
                        idx.push([i00, i10, i11]);
                        idx.push([i00, i11, i01]);
                    } else {
                        idx.push([i00, i10, i01]);
                        idx.push([i10, i11, i01]);
                    }
                }
            }
        }
    }
    (pos, idx)
}

/// Shoots rays from `origins` through every vertex, every edge midpoint,
/// axis and diagonal directions and random directions; all must hit.
fn assert_watertight(pos: &[Vec3], idx: &[[u32; 3]], origins: &[Vec3], rng: &mut Rng) {
    let tris: Vec<[Vec3; 3]> = idx.iter().map(|t| t.map(|i| pos[i as usize])).collect();
    let bvh = Bvh::build(&tris);
    // Both layouts of the indexed build give the soup's answers bit for bit.
    let layouts = [LeafLayout::Vertices, LeafLayout::Indexed].map(|l| Bvh::build_indexed(pos, idx, l));
    let mut targets: Vec<Vec3> = pos.to_vec();
    for t in &tris {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            targets.push(0.5 * (a + b));
        }
    }
    let mut count = 0;
    for &o in origins {
        let mut dirs: Vec<Vec3> = targets.iter().map(|&p| p - o).collect();
        for x in [-1.0f32, 0.0, 1.0] {
            for y in [-1.0f32, 0.0, 1.0] {
                for z in [-1.0f32, 0.0, 1.0] {
                    dirs.push(Vec3::new(x, y, z));
                }
            }
        }
        dirs.retain(|d| *d != Vec3::ZERO);
        dirs.extend((0..2000).map(|_| rng.dir()));
        for d in dirs {
            let r = Ray::new(o, d);
            let hit = bvh.intersect(&r, f32::INFINITY);
            assert!(hit.is_some(), "leak: o = {o}, d = {d}");
            assert!(bvh.occluded(&r, f32::INFINITY), "occlusion leak: o = {o}, d = {d}");
            for other in &layouts {
                assert_eq!(hit_bits(other.intersect(&r, f32::INFINITY)), hit_bits(hit), "{:?}", other.layout());
                assert!(other.occluded(&r, f32::INFINITY));
            }
            count += 1;
        }
    }
    assert!(count > 1000);
}

#[test]
fn watertight_sphere() {
    let mut rng = Rng(3);
    let (pos, idx) = uv_sphere(48, 24, 1.0);
    let mut origins = vec![Vec3::ZERO, Vec3::new(0.0, 0.0, 0.9), Vec3::new(0.3, -0.2, 0.1)];
    origins.extend((0..4).map(|_| rng.dir() * rng.range(0.0, 0.95)));
    assert_watertight(&pos, &idx, &origins, &mut rng);
    // Same sphere far from the origin.
    let far: Vec<Vec3> = pos.iter().map(|&p| p * 3.0 + Vec3::new(1e4, -2e3, 5e2)).collect();
    let origins: Vec<Vec3> = origins.iter().map(|&o| o * 3.0 + Vec3::new(1e4, -2e3, 5e2)).collect();
    assert_watertight(&far, &idx, &origins, &mut rng);
}

#[test]
fn watertight_cube() {
    let mut rng = Rng(5);
    let (pos, idx) = grid_cube(8);
    let mut origins = vec![Vec3::ZERO, Vec3::new(0.5, 0.5, 0.5), Vec3::new(-0.999, 0.25, 0.0)];
    origins.extend((0..4).map(|_| rng.vec(-0.99, 0.99)));
    assert_watertight(&pos, &idx, &origins, &mut rng);
}

#[test]
fn large_trees_prefetch_and_give_the_same_hits() {
    // 80 000 triangles take about 5 MB of nodes and blocks, above
    // `PREFETCH_BYTES`: the closest-hit queries run the prefetching copy
    // (either leaf layout),
    // which must answer exactly as the plain one; any-hit and filtered
    // queries run the plain ones.
    let mut rng = Rng(23);
    let tris = soup(&mut rng, 80_000, 10.0, 0.3);
    let big = Bvh::build(&tris);
    assert!(big.prefetch);
    assert!(!Bvh::build(&tris[..5_000]).prefetch);
    // The same triangles with indexed leaves (three vertices of their own
    // each): about 6 MB, prefetched too, and hit as the vertex leaves are.
    let pos: Vec<Vec3> = tris.iter().flatten().copied().collect();
    let idx: Vec<[u32; 3]> = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let compact = Bvh::build_indexed(&pos, &idx, LeafLayout::Indexed);
    assert!(compact.prefetch);
    assert!(!Bvh::build_indexed(&pos, &idx[..5_000], LeafLayout::Indexed).prefetch);
    let bits = hit_bits;
    for k in 0..3000 {
        let r = Ray::new(rng.vec(-12.0, 12.0), rng.dir());
        let p = PreparedRay::new(&r);
        let t_max = if k % 2 == 0 { f32::INFINITY } else { rng.range(0.0, 20.0) };
        let plain = big.intersect_isa::<false, false, false>(&p, t_max);
        assert_eq!(bits(big.intersect_isa::<false, false, true>(&p, t_max)), bits(plain), "ray {k}");
        assert_eq!(bits(big.intersect(&r, t_max)), bits(plain), "ray {k}: the public query");
        assert_eq!(bits(compact.intersect_isa::<false, true, true>(&p, t_max)), bits(plain), "indexed ray {k}");
        assert_eq!(bits(compact.intersect_isa::<false, true, false>(&p, t_max)), bits(plain), "indexed ray {k}");
        assert_eq!(bits(compact.intersect(&r, t_max)), bits(plain), "indexed ray {k}: the public query");
        assert_eq!(big.occluded(&r, t_max), big.occluded_isa::<false, false>(&p, t_max), "ray {k}");
        #[cfg(target_arch = "x86_64")]
        if crate::render::v3_enabled() {
            #[allow(unsafe_code)]
            // SAFETY: `v3_enabled` holds.
            let (a, b) = unsafe { (big.intersect_v3_prefetch(&p, t_max), big.intersect_v3(&p, t_max)) };
            assert_eq!(bits(a), bits(b), "v3 ray {k}");
            #[allow(unsafe_code)]
            // SAFETY: as above.
            let (a, b) =
                unsafe { (compact.intersect_v3_indexed_prefetch(&p, t_max), compact.intersect_v3_indexed(&p, t_max)) };
            assert_eq!((bits(a), bits(b)), (bits(plain), bits(plain)), "v3 indexed ray {k}");
        }
        let odd = |h: &Hit| h.prim % 3 != 1;
        assert_eq!(
            bits(big.intersect_filtered(&r, t_max, odd)),
            bits(big.intersect_filtered_isa::<false>(&r, t_max, odd)),
            "filtered ray {k}"
        );
    }
}

#[test]
#[cfg(target_arch = "x86_64")]
fn portable_and_v3_traversal_agree_bit_for_bit() {
    // `Bvh::intersect` / `occluded` run the x86-64-v3 copy where the
    // processor has it; the portable copy must give the very same answers.
    if !crate::render::v3_enabled() {
        eprintln!("only the portable traversal runs on this processor; nothing to compare");
        return;
    }
    let mut rng = Rng(11);
    let tris = soup(&mut rng, 5_000, 10.0, 0.8);
    let bvh = Bvh::build(&tris);
    let bits = hit_bits;
    let (pos, idx) = random_mesh(&mut rng, 5_000);
    let compact = Bvh::build_indexed(&pos, &idx, LeafLayout::Indexed);
    for k in 0..4000 {
        let r = Ray::new(rng.vec(-12.0, 12.0), rng.dir());
        let p = PreparedRay::new(&r);
        let t_max = if k % 2 == 0 { f32::INFINITY } else { rng.range(0.0, 20.0) };
        #[allow(unsafe_code)]
        // SAFETY: `v3_enabled` holds (checked above).
        let (v3_hit, v3_any) = unsafe { (bvh.intersect_v3(&p, t_max), bvh.occluded_v3(&p, t_max)) };
        assert_eq!(bits(v3_hit), bits(bvh.intersect_isa::<false, false, false>(&p, t_max)), "ray {k}");
        assert_eq!(v3_any, bvh.occluded_isa::<false, false>(&p, t_max), "ray {k}");
        assert_eq!(bits(bvh.intersect(&r, t_max)), bits(v3_hit), "ray {k}: the public query runs the v3 copy");
        #[allow(unsafe_code)]
        // SAFETY: as above.
        let (v3_hit, v3_any) =
            unsafe { (compact.intersect_v3_indexed(&p, t_max), compact.occluded_v3_indexed(&p, t_max)) };
        assert_eq!(bits(v3_hit), bits(compact.intersect_isa::<false, true, false>(&p, t_max)), "indexed ray {k}");
        assert_eq!(v3_any, compact.occluded_isa::<false, true>(&p, t_max), "indexed ray {k}");
        assert_eq!(bits(compact.intersect(&r, t_max)), bits(v3_hit), "indexed ray {k}");
        // Filtered (alpha) queries: the public ones run the v3 copy.
        let odd = |h: &Hit| h.prim % 3 != 1;
        for b in [&bvh, &compact] {
            assert_eq!(
                bits(b.intersect_filtered(&r, t_max, odd)),
                bits(b.intersect_filtered_isa::<false>(&r, t_max, odd)),
                "filtered ray {k}"
            );
            assert_eq!(
                b.occluded_filtered(&r, t_max, odd),
                b.occluded_filtered_isa::<false>(&r, t_max, odd),
                "filtered ray {k}"
            );
        }
    }
}
