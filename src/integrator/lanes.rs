//! The path tracer eight paths at a time: [`PathIntegrator::bounce`] for
//! eight independent paths in SIMD lanes (structure of arrays).
//!
//! Only the ray queries, the Sobol sets and light selection run lane by lane
//! (each is already SIMD within one path); the hit record, shading frame,
//! Lambertian BSDF, shadow-ray set-up, MIS weights, BSDF sampling, Russian
//! roulette and the next ray's offset run for all eight paths at once in
//! [`crate::math::lanes`] arithmetic. Every lane does the IEEE operations of
//! the one-path code in the same order, so each path, and the image, is the
//! same bit for bit (`tests/lanes.rs` checks).
//!
//! It covers the scenes where that pays and is simple to keep exact:
//! opaque triangle meshes (with or without shading normals), every material
//! an untextured `diffuse`, no `interface` surfaces and no instances
//! ([`World::supports_lanes`]); any lights. Other scenes run
//! [`PathIntegrator::li`].

use super::{PathIntegrator, RayCounts, World};
use crate::accel::Prepared8;
use crate::geometry::intersect::{OFFSET_ABS, OFFSET_REL};
use crate::geometry::Ray;
use crate::math::lanes::{lane3, set_lane3, Avx2, F8, V8, W};
use crate::math::sampling::power_heuristic;
use crate::math::{Vec2, Vec3};
use crate::sampler::{SampleStream, CAMERA_DIMENSIONS, DIMENSIONS_PER_BOUNCE};
use crate::spectrum::Rgb;
use std::f32::consts::{FRAC_1_PI, PI};

/// Eight paths' state between two ray casts (a lane's fields are
/// [`super::path::PathState`]'s; `eta_scale` is always 1 and `skips` 0 on
/// the scenes this runs on), one array per coordinate.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PathLanes {
    /// The rays to cast next.
    pub o: [[f32; W]; 3],
    pub d: [[f32; W]; 3],
    /// Radiance gathered so far, per channel.
    pub l: [[f32; W]; 3],
    /// Throughput, per channel.
    pub beta: [[f32; W]; 3],
    /// Scattering events so far.
    pub depth: [u32; W],
    /// The previous vertex (MIS on emitters hit by BSDF sampling): bit `i`
    /// set when lane `i`'s was a Dirac lobe (or the camera).
    pub specular: u32,
    pub prev_p: [[f32; W]; 3],
    pub prev_n: [[f32; W]; 3],
    pub prev_pdf: [f32; W],
    /// Bit `i` set while lane `i` holds a live path.
    pub active: u32,
}

/// The set bits of `m`, lowest first.
#[inline(always)]
fn lanes_of(mut m: u32) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (m != 0).then(|| {
            let i = m.trailing_zeros() as usize;
            m &= m - 1;
            i
        })
    })
}

/// Lane `i` of three channel arrays as a colour.
#[inline(always)]
fn rgb_lane(c: &[[f32; W]; 3], i: usize) -> Rgb {
    Rgb::new(c[0][i], c[1][i], c[2][i])
}

/// Writes colour `v` into lane `i` of three channel arrays.
#[inline(always)]
fn set_rgb_lane(c: &mut [[f32; W]; 3], i: usize, v: Rgb) {
    (c[0][i], c[1][i], c[2][i]) = (v.r, v.g, v.b);
}

impl PathLanes {
    /// Starts a path with camera ray `ray` in lane `i` ([`super::path::PathState::new`]).
    #[inline(always)]
    pub fn start(&mut self, i: usize, ray: Ray) {
        set_lane3(&mut self.o, i, ray.o);
        set_lane3(&mut self.d, i, ray.d);
        set_rgb_lane(&mut self.l, i, Rgb::ZERO);
        set_rgb_lane(&mut self.beta, i, Rgb::ONE);
        self.depth[i] = 0;
        self.specular |= 1 << i;
        set_lane3(&mut self.prev_p, i, ray.o);
        set_lane3(&mut self.prev_n, i, Vec3::ZERO);
        self.prev_pdf[i] = 0.0;
        self.active |= 1 << i;
    }

    /// Radiance gathered by lane `i`'s path.
    #[inline(always)]
    pub fn radiance(&self, i: usize) -> Rgb {
        rgb_lane(&self.l, i)
    }
}

/// The intersection code's `unit_or_zero`: `n` itself when `|n|²` is
/// exactly 1, else `normalize_or_zero`.
#[inline(always)]
fn unit_or_zero(n: V8) -> V8 {
    n.dot(n).eq(n.x.splat_like(1.0)).select_v(n, n.normalize_or_zero())
}

/// The intersection code's offset distance of a point bound `p`.
#[inline(always)]
fn offset_distance(p: V8) -> F8 {
    OFFSET_REL * p.abs().max_element() + OFFSET_ABS
}

/// The intersection code's `ulp_away3` per lane: `q` one ulp further in the
/// direction of `o`'s sign (zero or NaN `o`: `q`), on the integer bits.
#[inline(always)]
fn ulp_away(q: F8, o: F8) -> F8 {
    let (qb, ob) = (q.to_bits(), o.to_bits());
    let sign = qb.splat_as(0x8000_0000);
    let magnitude = F8::from_bits(qb).abs().to_bits();
    // All ones where `q` and `o` differ in sign (the step goes inward).
    let inward = qb.top_bits_differ(ob);
    let stepped = qb.wrapping_add(inward.or(qb.splat_as(1)));
    let zero = magnitude.eq(qb.splat_as(0));
    let bits = zero.select_u(ob.and(sign).or(qb.splat_as(1)), stepped);
    let inf = qb.splat_as(0x7f80_0000);
    let inward_m = inward.eq(qb.splat_as(u32::MAX));
    let movable = magnitude.lt(inf) | (magnitude.eq(inf) & inward_m);
    let z = o.splat_like(0.0);
    let nonzero = o.lt(z) | o.gt(z);
    F8::from_bits((movable & nonzero).select_u(bits, qb))
}

/// `offset_ray_origin(p, ng, w)` per lane.
#[inline(always)]
fn offset_ray_origin(p: V8, ng: V8, w: V8) -> V8 {
    let n = unit_or_zero(ng);
    let zero = n.is_zero();
    let n = n.dot(w).lt(p.x.splat_like(0.0)).select_v(-n, n);
    let off = n * offset_distance(p);
    let q = p + off;
    let moved = V8 { x: ulp_away(q.x, off.x), y: ulp_away(q.y, off.y), z: ulp_away(q.z, off.z) };
    zero.select_v(p, moved)
}

/// `spawn_ray_to(p0, n0, p1, n1)` per lane: the shadow ray's origin and
/// direction, and its `t_max`.
#[inline(always)]
fn spawn_ray_to(p0: V8, n0: V8, p1: V8, n1: V8) -> (V8, V8, F8) {
    let zero = p0.x.splat_like(0.0);
    let dist = offset_distance(p0.abs().max_ps(p1.abs()));
    let (n0, n1) = (unit_or_zero(n0), unit_or_zero(n1));
    let s0 = n0.dot(p1 - p0).lt(zero).select_v(-n0, n0);
    let o = p0 + s0 * dist;
    let s1 = n1.dot(o - p1).lt(zero).select_v(-n1, n1);
    let end = p1 + s1 * dist;
    let o = s1.dot(o - p1).lt(dist).select_v(o + s1 * dist, o);
    let end = s0.dot(end - p0).lt(dist).select_v(end + s0 * dist, end);
    let d = end - o;
    let len = d.dot(d).sqrt();
    let one = zero.splat_like(1.0);
    let t_max = n1.is_zero().select(one, len.gt(zero).select(1.0 - (dist / len).min(zero.splat_like(0.25)), zero));
    (o, d, t_max)
}

/// `math::sampling::sin_cos_quarter` per lane.
#[inline(always)]
fn sin_cos_quarter(phi: F8) -> (F8, F8) {
    let x2 = phi * phi;
    let s = phi
        * (1.0 + x2 * (-1.0f32 / 6.0 + x2 * (1.0f32 / 120.0 + x2 * (-1.0f32 / 5040.0 + x2 * (1.0f32 / 362_880.0)))));
    let c = 1.0 + x2 * (-0.5f32 + x2 * (1.0f32 / 24.0 + x2 * (-1.0f32 / 720.0 + x2 * (1.0f32 / 40_320.0))));
    (s, c)
}

/// `math::sampling::cosine_hemisphere(u)` per lane (concentric disk, Malley's method).
#[inline(always)]
fn cosine_hemisphere(ux: F8, uy: F8) -> V8 {
    let (ox, oy) = (2.0 * ux - 1.0, 2.0 * uy - 1.0);
    let zero = ux.splat_like(0.0);
    let centre = ox.eq(zero) & oy.eq(zero);
    let x_major = ox.abs().gt(oy.abs());
    let (num, r) = (x_major.select(oy, ox), x_major.select(ox, oy));
    let (s, c) = sin_cos_quarter((PI / 4.0) * (num / r));
    let (a, b) = (x_major.select(c, s), x_major.select(s, c));
    let (dx, dy) = (centre.select(zero, r * a), centre.select(zero, r * b));
    let z = (1.0 - dx * dx - dy * dy).max(zero).sqrt();
    V8 { x: dx, y: dy, z }
}

/// `power_heuristic(f, g)` per lane.
#[inline(always)]
fn power_heuristic8(f: F8, g: F8) -> F8 {
    let (f2, g2) = (f * f, g * g);
    let sum = f2 + g2;
    let (zero, one) = (f.splat_like(0.0), f.splat_like(1.0));
    f2.is_infinite().select(one, sum.eq(zero).select(zero, f2 / sum))
}

/// A shading frame per lane (`Frame::from_normal`, Duff et al.).
#[derive(Clone, Copy)]
struct Frame8 {
    s: V8,
    t: V8,
    n: V8,
}

impl Frame8 {
    #[inline(always)]
    fn from_normal(n: V8) -> Frame8 {
        let sign = n.z.sign_one();
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = V8 { x: 1.0 + sign * n.x * n.x * a, y: sign * b, z: -sign * n.x };
        let t = V8 { x: b, y: sign + n.y * n.y * a, z: -n.y };
        Frame8 { s, t, n }
    }
    #[inline(always)]
    fn to_local(self, v: V8) -> V8 {
        V8 { x: v.dot(self.s), y: v.dot(self.t), z: v.dot(self.n) }
    }
    #[inline(always)]
    fn to_world(self, v: V8) -> V8 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

impl PathIntegrator {
    /// One step of every live path in `st`: casts its ray, adds emission
    /// there, estimates direct light, samples the next ray (the work of
    /// [`PathIntegrator::li`]'s loop body for each lane). Returns the lanes
    /// whose path ended (their bits are cleared from `st.active`). The world
    /// must pass [`World::supports_lanes`].
    #[inline(always)]
    pub(crate) fn bounce_lanes(
        &self,
        t: Avx2,
        world: &World,
        st: &mut PathLanes,
        streams: &mut [SampleStream; W],
        rays: &mut RayCounts,
    ) -> u32 {
        let act = st.active;
        // Closest hits lane by lane, and the hits' vertices into lanes.
        let (bvh, map) = world.opaque_triangles();
        let mut vtx = [[[0.0f32; W]; 3]; 6];
        let (mut b1, mut b2) = ([0.0f32; W], [0.0f32; W]);
        let mut light = [u32::MAX; W];
        let mut refl = [[0.0f32; W]; 3];
        let (mut hit, mut with_normals) = (0u32, 0u32);
        let prepared = Prepared8::new(t, &st.o, &st.d);
        for i in lanes_of(act) {
            rays.closest += 1;
            let Some(h) = bvh.intersect_lane(&prepared, i, f32::INFINITY) else { continue };
            hit |= 1 << i;
            let (shape, tri) = map.get(h.prim);
            let mesh = &world.shape(shape).mesh;
            let [ia, ib, ic] = mesh.indices[tri as usize];
            // One bounds check for the three indices (the per-vertex arrays
            // are as long as `positions`), as in `World::world_triangle_hit`.
            let nv = mesh.positions.len();
            assert!((ia.max(ib).max(ic) as usize) < nv, "triangle index out of range");
            let corners = [ia as usize, ib as usize, ic as usize];
            for (k, &v) in corners.iter().enumerate() {
                set_lane3(&mut vtx[k], i, mesh.positions[v]);
            }
            if !mesh.normals.is_empty() {
                with_normals |= 1 << i;
                let normals = &mesh.normals[..nv];
                for (k, &v) in corners.iter().enumerate() {
                    set_lane3(&mut vtx[3 + k], i, normals[v]);
                }
            }
            (b1[i], b2[i]) = (h.b1, h.b2);
            light[i] = world.prim_light(h.prim);
            set_rgb_lane(&mut refl, i, world.lane_reflectance(shape));
        }
        let miss = act & !hit;
        if miss != 0 && world.lights.has_environment() {
            for i in lanes_of(miss) {
                let d = lane3(&st.d, i);
                let le = world.lights.le_escape(d);
                if !le.is_black() {
                    let w = if st.specular >> i & 1 != 0 {
                        1.0
                    } else {
                        power_heuristic(st.prev_pdf[i], world.lights.pdf_escape(d))
                    };
                    let l = rgb_lane(&st.l, i) + rgb_lane(&st.beta, i) * le * w;
                    set_rgb_lane(&mut st.l, i, l);
                }
            }
        }

        // The hit record (`World::world_triangle_hit`).
        let zero = t.splat(0.0);
        let (b1, b2) = (t.load(&b1), t.load(&b2));
        let [a, b, c, na, nb, nc] = vtx.map(|v| t.load_v(&v));
        let b0 = 1.0 - b1 - b2;
        let p = a * b0 + b * b1 + c * b2;
        let ng = (b - a).cross(c - a).normalize_or_zero();
        // Interpolated shading normals; the geometric normal turned to their side.
        let n = (na * b0 + nb * b1 + nc * b2).normalize_or_zero();
        let has_n = t.mask(with_normals);
        let ng = (has_n & n.dot(ng).lt(zero)).select_v(-ng, ng);
        let ns = (has_n & !n.is_zero()).select_v(n, ng);
        let wo = -t.load_v(&st.d);
        let (p_l, ng_l, wo_l) = (p.lanes(), ng.lanes(), wo.lanes());

        // Emission reached by the previous bounce (or seen directly).
        let emissive = hit & !t.load_u(&light).eq(t.splat_u(u32::MAX)).bits();
        for i in lanes_of(emissive) {
            let le = world.lights.emitted(light[i], lane3(&ng_l, i), lane3(&wo_l, i));
            if !le.is_black() {
                let w = if st.specular >> i & 1 != 0 {
                    1.0
                } else {
                    let pdf = world.lights.pdf(light[i], lane3(&st.prev_p, i), lane3(&st.prev_n, i), lane3(&p_l, i));
                    power_heuristic(st.prev_pdf[i], pdf)
                };
                let l = rgb_lane(&st.l, i) + rgb_lane(&st.beta, i) * le * w;
                set_rgb_lane(&mut st.l, i, l);
            }
        }
        let depth = t.load_u(&st.depth);
        let at_max = depth.eq(t.splat_u(self.max_depth)).bits();
        let mut live = hit & !at_max;
        let depth = depth.increment(t.mask(live));
        st.depth = depth.to_array();

        // Shading frame on the side the path arrives from.
        let inside = ng.dot(wo).lt(zero);
        let sign = inside.select(t.splat(-1.0), t.splat(1.0));
        let (ng, ns) = (ng * sign, ns * sign);
        let frame = Frame8::from_normal(ns);
        let wo_local = frame.to_local(wo);
        let refl8 = [t.load(&refl[0]), t.load(&refl[1]), t.load(&refl[2])];
        let black = (refl8[0].eq(zero) & refl8[1].eq(zero) & refl8[2].eq(zero)).bits();

        // The bounce's eight sample dimensions, lane by lane.
        let mut rows = [[0.0f32; 8]; W];
        for i in lanes_of(live) {
            rows[i] = streams[i].set_8d(CAMERA_DIMENSIONS + (st.depth[i] - 1) * DIMENSIONS_PER_BOUNCE);
        }
        // `u[k][i]`: dimension `k` of lane `i`.
        let u = t.transpose(&rows);

        // Next-event estimation: a light chosen per lane (a black diffuse
        // surface counts as specular and takes none, as in `bounce`); a
        // point on an area triangle or parallelogram in lanes, other
        // lights' samples lane by lane.
        let (p_l, ns_l) = (p.lanes(), ns.lanes());
        let (mut lp, mut ln, mut lwi) = ([[0.0f32; W]; 3], [[0.0f32; W]; 3], [[0.0f32; W]; 3]);
        let (mut lrad, mut lpdf, mut ldelta) = ([[0.0f32; W]; 3], [1.0f32; W], 0u32);
        let mut tv = [[[0.0f32; W]; 3]; 3];
        let (mut tn, mut tl) = ([[0.0f32; W]; 3], [[0.0f32; W]; 3]);
        let (mut tarea, mut tpmf, mut talpha) = ([1.0f32; W], [0.0f32; W], [1.0f32; W]);
        let (mut sampled, mut tri, mut two_sided, mut par) = (0u32, 0u32, 0u32, 0u32);
        let single = world.lights.single_triangle();
        let per_lane = if single.is_some() { 0 } else { live & !black };
        for i in lanes_of(per_lane) {
            let (pr, nr) = (lane3(&p_l, i), lane3(&ns_l, i));
            match world.lights.select_triangle(pr, nr, u[4][i]) {
                None => {}
                Some((pmf, Some((l, alpha)))) => {
                    tri |= 1 << i;
                    for (k, v) in l.v.iter().enumerate() {
                        set_lane3(&mut tv[k], i, *v);
                    }
                    set_lane3(&mut tn, i, l.n);
                    set_rgb_lane(&mut tl, i, l.radiance);
                    (tarea[i], tpmf[i], talpha[i]) = (l.area, pmf, alpha);
                    two_sided |= (l.two_sided as u32) << i;
                    par |= (l.parallelogram as u32) << i;
                }
                Some((_, None)) => {
                    let Some(ls) = world.lights.sample(pr, nr, u[4][i], Vec2::new(u[0][i], u[1][i])) else { continue };
                    sampled |= 1 << i;
                    set_lane3(&mut lp, i, ls.p);
                    set_lane3(&mut ln, i, ls.n);
                    set_lane3(&mut lwi, i, ls.wi);
                    set_rgb_lane(&mut lrad, i, ls.radiance);
                    lpdf[i] = ls.pdf;
                    ldelta |= (ls.is_delta as u32) << i;
                }
            }
        }
        let (mut lp, mut ln, mut lwi) = (t.load_v(&lp), t.load_v(&ln), t.load_v(&lwi));
        let mut lrad = lrad.map(|c| t.load(&c));
        let mut lpdf = t.load(&lpdf);
        // The one light of the scene (the common case): no choice to make
        // (`select` gives it probability 1), its data the same in all lanes.
        let splat3 = |v: Vec3| V8 { x: t.splat(v.x), y: t.splat(v.y), z: t.splat(v.z) };
        let light_data = match single {
            Some((l, alpha)) => {
                tri = live & !black;
                two_sided = if l.two_sided { u32::MAX } else { 0 };
                par = if l.parallelogram { u32::MAX } else { 0 };
                let rgb = [t.splat(l.radiance.r), t.splat(l.radiance.g), t.splat(l.radiance.b)];
                (l.v.map(splat3), splat3(l.n), rgb, t.splat(l.area), t.splat(1.0), t.splat(alpha))
            }
            None => (
                tv.map(|v| t.load_v(&v)),
                t.load_v(&tn),
                tl.map(|c| t.load(&c)),
                t.load(&tarea),
                t.load(&tpmf),
                t.load(&talpha),
            ),
        };
        if tri != 0 {
            // `LightSet::sample` on a `TriangleLight` (`point_a`: uniform by area).
            let ([a, b, c], n, tl, tarea, tpmf, alpha) = light_data;
            let (ux, uy) = (t.load(&u[0]), t.load(&u[1]));
            let lower = ux.lt(uy);
            let b0 = lower.select(ux / 2.0, ux - uy / 2.0);
            let b1 = lower.select(uy - ux / 2.0, uy / 2.0);
            let b2 = 1.0 - b0 - b1;
            let on_tri = a * b0 + b * b1 + c * b2;
            let on_par = a + (b - a) * ux + (c - a) * uy;
            let q = t.mask(par).select_v(on_par, on_tri);
            let d = q - p;
            let dist2 = d.dot(d);
            let dist = dist2.sqrt();
            let wi = d / dist;
            let cos = n.dot(-wi);
            let emits = t.mask(two_sided) | cos.gt(zero);
            let rad = tl.map(|c| emits.select(c, zero));
            let rad_black = (rad[0].eq(zero) & rad[1].eq(zero) & rad[2].eq(zero)).bits();
            let ok = tri & dist2.gt(zero).bits() & !rad_black & !cos.eq(zero).bits();
            let pdf = tpmf * dist2 / (cos.abs() * tarea);
            let m = t.mask(ok);
            (lp, ln, lwi) = (m.select_v(q, lp), m.select_v(n, ln), m.select_v(wi, lwi));
            for k in 0..3 {
                lrad[k] = m.select(rad[k] * alpha, lrad[k]);
            }
            lpdf = m.select(pdf, lpdf);
            sampled |= ok;
        }
        let mut l8 = [t.load(&st.l[0]), t.load(&st.l[1]), t.load(&st.l[2])];
        let mut beta = [t.load(&st.beta[0]), t.load(&st.beta[1]), t.load(&st.beta[2])];
        if sampled != 0 {
            let wi_local = frame.to_local(lwi);
            let same_side = !(lwi.dot(ng).gt(zero).bits() ^ wi_local.z.gt(zero).bits());
            let upper = wo_local.z.gt(zero) & wi_local.z.gt(zero);
            let f = refl8.map(|r| upper.select(r * FRAC_1_PI, zero));
            let f_black = (f[0].eq(zero) & f[1].eq(zero) & f[2].eq(zero)).bits();
            let candidates = sampled & same_side & !f_black;
            if candidates != 0 {
                let (so, sd, t_max) = spawn_ray_to(p, ng, lp, ln);
                let (so, sd, t_max) = (so.lanes(), sd.lanes(), t_max.to_array());
                let mut unblocked = 0u32;
                let prepared = Prepared8::new(t, &so, &sd);
                for i in lanes_of(candidates) {
                    rays.shadow += 1;
                    // `World::shadow_blocked` of a world without interfaces
                    // (`World::supports_lanes`).
                    if !bvh.occluded_lane(&prepared, i, t_max[i]) {
                        unblocked |= 1 << i;
                    }
                }
                let bsdf_pdf = upper.select(wi_local.z.max(zero) * FRAC_1_PI, zero);
                let w = t.mask(ldelta).select(t.splat(1.0), power_heuristic8(lpdf, bsdf_pdf));
                let scale = wi_local.z.abs() * w / lpdf;
                let add = t.mask(unblocked);
                for k in 0..3 {
                    l8[k] = add.select(l8[k] + beta[k] * f[k] * lrad[k] * scale, l8[k]);
                }
            }
        }
        st.l = l8.map(F8::to_array);

        // Continue by sampling the Lambertian BSDF (cosine-weighted).
        live &= wo_local.z.gt(zero).bits();
        let wi_l = cosine_hemisphere(t.load(&u[2]), t.load(&u[3]));
        let pdf = wi_l.z.max(zero) * FRAC_1_PI;
        live &= pdf.gt(zero).bits();
        let wi = frame.to_world(wi_l);
        live &= !(wi.dot(ng).gt(zero).bits() ^ wi_l.z.gt(zero).bits());
        let lm = t.mask(live);
        for k in 0..3 {
            beta[k] = lm.select(beta[k] * refl8[k], beta[k]);
        }
        live &= !(beta[0].eq(zero) & beta[1].eq(zero) & beta[2].eq(zero)).bits();
        st.specular &= !live;
        let lm = t.mask(live);
        st.prev_pdf = lm.select(pdf, t.load(&st.prev_pdf)).to_array();
        st.prev_p = lm.select_v(p, t.load_v(&st.prev_p)).lanes();
        st.prev_n = lm.select_v(ns, t.load_v(&st.prev_n)).lanes();

        // Russian roulette (see `bounce`).
        let m = beta[0].max(beta[1]).max(beta[2]);
        let roulette = m.lt(t.splat(1.0)) & depth.gt(t.splat_u(self.rr_depth));
        let q = roulette.select((1.0 - m).max(zero), zero);
        live &= !t.load(&u[5]).lt(q).bits();
        let rr_weight = roulette.select(1.0 / (1.0 - q), t.splat(1.0));
        let lm = t.mask(live);
        st.beta = beta.map(|b| lm.select(b * rr_weight, b).to_array());
        st.o = lm.select_v(offset_ray_origin(p, ng, wi), t.load_v(&st.o)).lanes();
        st.d = lm.select_v(wi, t.load_v(&st.d)).lanes();
        let ended = act & !live;
        st.active = live;
        ended
    }
}
