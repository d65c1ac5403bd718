//! Property tests of the BVH and of robust ray spawning.
//!
//! * `Bvh::intersect` / `Bvh::occluded` agree with brute force over
//!   `intersect_triangle` on random triangle soups and rays, and the indexed
//!   leaves of the same triangles as a mesh give the same hits bit for bit.
//! * Rays leaving a surface through `offset_ray_origin` never re-hit the
//!   triangle they start on, also far from the origin (1e4).
//! * `spawn_ray_to` between the floor and the wall of a 90° corner is never
//!   occluded by those two faces.
//! * The filtered (alpha) traversal equals brute force over the accepted
//!   triangles; `BoxBvh` over spheres equals brute force.

use eclat::accel::{Bvh, Hit, LeafLayout};
use eclat::geometry::{intersect_triangle, offset_ray_origin, spawn_ray_to, Ray};
use eclat::math::{Mat3, Vec3};
use proptest::prelude::*;

fn vec3(r: f32) -> impl Strategy<Value = Vec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A triangle: random centre, random corner offsets of a random scale.
fn triangle() -> impl Strategy<Value = [Vec3; 3]> {
    (vec3(10.0), prop_oneof![Just(0.05f32), Just(0.5), Just(3.0)], vec3(1.0), vec3(1.0), vec3(1.0))
        .prop_map(|(c, s, a, b, d)| [c + a * s, c + b * s, c + d * s])
}

/// 1–200 triangles; some duplicated (exact ties in `t`) and some sharing an
/// edge with the previous one (rays through shared edges).
fn soup() -> impl Strategy<Value = Vec<[Vec3; 3]>> {
    prop::collection::vec((triangle(), 0u8..10), 1..200).prop_map(|v| {
        let mut out: Vec<[Vec3; 3]> = Vec::with_capacity(v.len());
        for (t, kind) in v {
            match (kind, out.last().copied()) {
                (0, Some(prev)) => out.push(prev),
                (1, Some(prev)) => out.push([prev[1], prev[0], t[2]]),
                _ => out.push(t),
            }
        }
        out
    })
}

/// Directions: generic, axis-aligned / with zero components, or aimed at a
/// vertex of the soup (index chosen later).
#[derive(Clone, Debug)]
enum Dir {
    Free(Vec3),
    Lattice(Vec3),
    AtVertex(usize),
}

fn dir() -> impl Strategy<Value = Dir> {
    prop_oneof![
        4 => vec3(1.0).prop_filter("nonzero", |d| d.length() > 1e-3).prop_map(Dir::Free),
        1 => (-1i8..=1, -1i8..=1, -1i8..=1)
            .prop_filter("nonzero", |&(x, y, z)| (x, y, z) != (0, 0, 0))
            .prop_map(|(x, y, z)| Dir::Lattice(Vec3::new(x as f32, y as f32, z as f32))),
        2 => any::<usize>().prop_map(Dir::AtVertex),
    ]
}

fn t_max() -> impl Strategy<Value = f32> {
    prop_oneof![2 => Just(f32::INFINITY), 1 => 0.0f32..30.0]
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

/// A rotation from three angles.
fn rotation() -> impl Strategy<Value = Mat3> {
    (0.0f32..6.3, 0.0f32..6.3, 0.0f32..6.3)
        .prop_map(|(a, b, c)| Mat3::from_rotation_z(a) * Mat3::from_rotation_y(b) * Mat3::from_rotation_x(c))
}

/// A scene translation: near the origin or around 1e4.
fn translation() -> impl Strategy<Value = Vec3> {
    prop_oneof![Just(Vec3::ZERO), vec3(10.0), vec3(1e4), Just(Vec3::new(1e4, -1e4, 1e4))]
}

/// Barycentric weights, including points on edges and at vertices.
fn barycentrics() -> impl Strategy<Value = (f32, f32)> {
    prop_oneof![
        4 => (0.0f32..1.0, 0.0f32..1.0).prop_map(|(a, b)| if a + b > 1.0 { (1.0 - a, 1.0 - b) } else { (a, b) }),
        1 => (0.0f32..1.0).prop_map(|a| (a, 0.0)),
        1 => (0.0f32..1.0).prop_map(|a| (a, 1.0 - a)),
        1 => prop_oneof![Just((0.0, 0.0)), Just((1.0, 0.0)), Just((0.0, 1.0))],
    ]
}

fn interp(t: &[Vec3; 3], b1: f32, b2: f32) -> Vec3 {
    t[0] * (1.0 - b1 - b2) + t[1] * b1 + t[2] * b2
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn bvh_matches_brute_force(
        tris in soup(),
        rays in prop::collection::vec((vec3(15.0), dir(), t_max()), 32),
    ) {
        let bvh = Bvh::build(&tris);
        prop_assert_eq!(bvh.len(), tris.len());
        // The soup as an indexed mesh (bit-identical vertices shared: the
        // duplicated and edge-sharing triangles share vertices).
        let mut ids = std::collections::HashMap::new();
        let mut pos = Vec::new();
        let idx: Vec<[u32; 3]> = tris
            .iter()
            .map(|t| t.map(|v| *ids.entry(v.to_array().map(f32::to_bits)).or_insert_with(|| {
                pos.push(v);
                (pos.len() - 1) as u32
            })))
            .collect();
        let compact = Bvh::build_indexed(&pos, &idx, LeafLayout::Indexed);
        let bits = |h: Option<Hit>| h.map(|h| (h.prim, h.t.to_bits(), h.b1.to_bits(), h.b2.to_bits()));
        for (o, d, t_max) in rays {
            let d = match d {
                Dir::Free(d) | Dir::Lattice(d) => d,
                Dir::AtVertex(i) => tris[i % tris.len()][i % 3] - o,
            };
            if d == Vec3::ZERO {
                continue;
            }
            let ray = Ray::new(o, d);
            let got = bvh.intersect(&ray, t_max);
            prop_assert_eq!(bits(compact.intersect(&ray, t_max)), bits(got));
            prop_assert_eq!(compact.occluded(&ray, t_max), bvh.occluded(&ray, t_max));
            let want = brute_closest(&tris, &ray, t_max);
            prop_assert_eq!(got.map(|h| h.t), want.map(|w| w.0), "ray {:?} t_max {}", ray, t_max);
            if let (Some(g), Some(w)) = (got, want) {
                let t = &tris[g.prim as usize];
                let again = intersect_triangle(&ray, t_max, t[0], t[1], t[2]);
                prop_assert_eq!(again, Some((g.t, g.b1, g.b2)));
                // Same primitive unless two triangles tie at exactly this t.
                prop_assert!(g.prim == w.1 || again.unwrap().0 == w.0);
            }
            prop_assert_eq!(bvh.occluded(&ray, t_max), want.is_some());
        }
    }

    #[test]
    fn offset_ray_never_rehits_its_triangle(
        tri in triangle(),
        rot in rotation(),
        shift in translation(),
        bary in barycentrics(),
        incoming in vec3(20.0),
        outgoing in prop::collection::vec(vec3(1.0), 16),
    ) {
        let tri = tri.map(|v| rot * v + shift);
        let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
        prop_assume!(ng.length() > 1e-6 * (tri[1] - tri[0]).length().max((tri[2] - tri[0]).length()).powi(2));
        // The hit point as the renderer computes it: barycentrics of a hit.
        let target = interp(&tri, bary.0, bary.1);
        let from = target + incoming + ng.normalize() * 0.5;
        let ray = Ray::new(from, target - from);
        let p = match intersect_triangle(&ray, f32::INFINITY, tri[0], tri[1], tri[2]) {
            Some((_, b1, b2)) => interp(&tri, b1, b2),
            None => target,
        };
        for w in outgoing {
            prop_assume!(w != Vec3::ZERO);
            let o = offset_ray_origin(p, ng, w);
            let leaving = Ray::new(o, w);
            let hit = intersect_triangle(&leaving, f32::INFINITY, tri[0], tri[1], tri[2]);
            prop_assert!(hit.is_none(), "self-hit {:?} from p = {} (o = {}, w = {})", hit, p, o, w);
        }
    }

    #[test]
    fn spawn_ray_between_floor_and_wall_is_unoccluded(
        rot in rotation(),
        shift in translation(),
        scale in prop_oneof![Just(1.0f32), Just(0.01), Just(100.0)],
        // Barycentrics of points near the shared corner edge; the weight of
        // the third vertex is the distance from the corner line.
        f in (0.0f32..1.0, prop_oneof![Just(0.0f32), 0.0f32..1e-4, 0.0f32..0.05, 0.0f32..1.0]),
        w in (0.0f32..1.0, prop_oneof![Just(0.0f32), 0.0f32..1e-4, 0.0f32..0.05, 0.0f32..1.0]),
        flip in (any::<bool>(), any::<bool>()),
        light in (0.01f32..1.0, 0.01f32..1.0, -1.0f32..1.0),
    ) {
        let l = scale;
        let xf = |v: Vec3| rot * (v * l) + shift;
        // Corner along z: floor y = 0 (x > 0), wall x = 0 (y > 0); shared
        // vertices a, b are bit-identical in both faces.
        let (a, b) = (xf(Vec3::new(0.0, 0.0, -1.0)), xf(Vec3::new(0.0, 0.0, 1.0)));
        let (fc, fd) = (xf(Vec3::new(1.0, 0.0, 1.0)), xf(Vec3::new(1.0, 0.0, -1.0)));
        let (wc, wd) = (xf(Vec3::new(0.0, 1.0, 1.0)), xf(Vec3::new(0.0, 1.0, -1.0)));
        let floor = [[a, b, fc], [a, fc, fd]];
        let wall = [[a, b, wc], [a, wc, wd]];
        let tris = vec![floor[0], floor[1], wall[0], wall[1]];
        let bvh = Bvh::build(&tris);
        let sign = |s: bool| if s { -1.0 } else { 1.0 };
        let n_floor = (b - a).cross(fc - a) * sign(flip.0);
        let n_wall = (b - a).cross(wc - a) * sign(flip.1);
        // Weights (b_a, b_b, b_c) with b_c = distance parameter from the corner.
        let point = |t: &[Vec3; 3], (u, c): (f32, f32)| {
            let c = c.min(1.0);
            let bb = u * (1.0 - c);
            t[0] * (1.0 - bb - c) + t[1] * bb + t[2] * c
        };
        let p0 = point(&floor[0], f);
        let p1 = point(&wall[0], w);
        let (ray, t_max) = spawn_ray_to(p0, n_floor, p1, n_wall);
        prop_assert!(!bvh.occluded(&ray, t_max), "floor -> wall occluded: p0 = {}, p1 = {}", p0, p1);
        prop_assert!(bvh.intersect(&ray, t_max).is_none());
        let (ray, t_max) = spawn_ray_to(p1, n_wall, p0, n_floor);
        prop_assert!(!bvh.occluded(&ray, t_max), "wall -> floor occluded: p1 = {}, p0 = {}", p1, p0);
        // Toward a point light inside the room. With no normal at the light
        // end nothing tells where the other face is, so a point on (within
        // rounding of) the corner edge may start behind it: only points well
        // off the edge, relative to the float spacing of the scene, are tested.
        let ulp = (shift.abs().max_element() + 2.0 * l) * f32::EPSILON;
        let lp = xf(Vec3::new(light.0, light.1, light.2));
        for (p, n, c) in [(p0, n_floor, f.1), (p1, n_wall, w.1)] {
            if c.min(light.0).min(light.1) * l < 1e3 * ulp {
                continue;
            }
            let (ray, t_max) = spawn_ray_to(p, n, lp, Vec3::ZERO);
            prop_assert!(!bvh.occluded(&ray, t_max), "toward light occluded: p = {}", p);
        }
    }
}

/// Rays leaving a closed, curved mesh far from the origin never re-hit the
/// triangle they leave (the neighbours may legitimately be hit).
#[test]
fn offset_rays_leave_a_distant_mesh() {
    let (nu, nv) = (64usize, 32usize);
    let centre = Vec3::new(1e4, -1e4, 1e4);
    let vert = |i: usize, j: usize| {
        let th = std::f32::consts::PI * j as f32 / nv as f32;
        let ph = std::f32::consts::TAU * (i % nu) as f32 / nu as f32;
        let r = 5.0 * (1.0 + 0.1 * (5.0 * ph).sin() * (3.0 * th).sin());
        centre + r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
    };
    let mut tris = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            tris.push([vert(i, j), vert(i, j + 1), vert(i + 1, j + 1)]);
            tris.push([vert(i, j), vert(i + 1, j + 1), vert(i + 1, j)]);
        }
    }
    let bvh = Bvh::build(&tris);
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut rnd = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut checked = 0;
    for _ in 0..20_000 {
        let prim = ((rnd() * tris.len() as f32) as usize).min(tris.len() - 1);
        let t = &tris[prim];
        let ng = (t[1] - t[0]).cross(t[2] - t[0]);
        if ng.length() == 0.0 {
            continue;
        }
        let (mut b1, mut b2) = (rnd(), rnd());
        if b1 + b2 > 1.0 {
            (b1, b2) = (1.0 - b1, 1.0 - b2);
        }
        let p = interp(t, b1, b2);
        let w = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
        let o = offset_ray_origin(p, ng, w);
        if let Some(h) = bvh.intersect(&Ray::new(o, w), f32::INFINITY) {
            assert_ne!(h.prim as usize, prim, "self-hit at t = {} from p = {p}", h.t);
        }
        checked += 1;
    }
    assert!(checked > 19_000);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The filtered traversal equals brute force over the accepted triangles
    /// (here: even triangle indices), for closest and any hit.
    #[test]
    fn filtered_traversal_matches_brute_force(tris in soup(), o in vec3(15.0), d in vec3(1.0), t_max in t_max()) {
        prop_assume!(d.length() > 1e-3);
        let bvh = Bvh::build(&tris);
        let ray = Ray::new(o, d);
        let keep = |h: &eclat::accel::Hit| h.prim.is_multiple_of(2);
        let mut best: Option<(f32, u32)> = None;
        for (i, t) in tris.iter().enumerate().filter(|(i, _)| i.is_multiple_of(2)) {
            if let Some((th, _, _)) = intersect_triangle(&ray, best.map_or(t_max, |b| b.0), t[0], t[1], t[2]) {
                best = Some((th, i as u32));
            }
        }
        let got = bvh.intersect_filtered(&ray, t_max, keep);
        prop_assert_eq!(got.map(|h| h.t), best.map(|b| b.0));
        prop_assert_eq!(bvh.occluded_filtered(&ray, t_max, keep), best.is_some());
        prop_assert!(bvh.intersect_filtered(&ray, t_max, |_| false).is_none());
    }

    /// `BoxBvh` closest/any with an exact leaf test (spheres) equals brute force.
    #[test]
    fn box_bvh_matches_brute_force(
        centres in prop::collection::vec((vec3(10.0), 0.1f32..2.0), 1..150), o in vec3(15.0), d in vec3(1.0),
    ) {
        prop_assume!(d.length() > 1e-3);
        use eclat::geometry::{Quadric, QuadricKind};
        let quads: Vec<Quadric> = centres
            .iter()
            .map(|&(c, r)| {
                let m = glam::DMat4::from_translation(c.as_dvec3());
                Quadric::new(QuadricKind::sphere(r as f64, -(r as f64), r as f64, 360.0), m, false).unwrap()
            })
            .collect();
        let boxes: Vec<_> = quads.iter().map(|q| q.world_bounds()).collect();
        let bvh = eclat::accel::BoxBvh::build(&boxes);
        let ray = Ray::new(o, d);
        let brute = quads.iter().filter_map(|q| q.intersect(&ray, f32::INFINITY)).map(|h| h.t).fold(f32::INFINITY, f32::min);
        let t = bvh.closest(&ray, f32::INFINITY, |k, tm| quads[k as usize].intersect(&ray, tm).map(|h| h.t));
        prop_assert_eq!(t, brute);
        prop_assert_eq!(bvh.any(&ray, f32::INFINITY, |k| quads[k as usize].intersect(&ray, f32::INFINITY).is_some()), brute.is_finite());
    }
}
