//! Light sources and light sampling.
//!
//! Each emissive triangle is a light, sampled uniformly by area, except that
//! two consecutive triangles of a mesh that make up a parallelogram (the usual
//! quad split in two) are one parallelogram light; emissive
//! spheres, disks and cylinders are [`ShapeLight`]s; point, spot,
//! distant and infinite (environment) lights come from the scene's
//! [`LightDesc`] list. Next-event estimation chooses among the lights with a
//! position through a light BVH ([`LightBvh`]) and among distant and
//! infinite lights by power.

mod analytic;
mod bvh;
mod emission;
mod env;
mod shape;

pub use analytic::{EnvLight, Light, LightDesc};
pub use bvh::{LightBounds, LightBvh};
pub use emission::EmissionSample;
pub use env::{
    equal_area_sphere_to_square, equal_area_square_to_sphere, lat_long_to_sphere, sphere_to_lat_long, Distribution2D,
    EnvMapping, EnvironmentMap,
};
pub use shape::{ShapeLight, ShapeSample};

use crate::math::sampling::uniform_triangle;
use crate::math::{Vec2, Vec3};
use crate::scene::{Scene, Surface};
use crate::spectrum::Rgb;
use glam::Vec3A;

/// One emissive triangle, or parallelogram.
#[derive(Clone, Copy, Debug)]
pub struct TriangleLight {
    /// Corners; for a parallelogram, one corner and its two neighbours (the
    /// fourth corner is `v[1] + v[2] - v[0]`).
    pub v: [Vec3; 3],
    /// Unit front normal (emission side of one-sided lights).
    pub n: Vec3,
    /// Area.
    pub area: f32,
    /// Emitted radiance.
    pub radiance: Rgb,
    /// Emits from both sides.
    pub two_sided: bool,
    /// The light is the parallelogram spanned by `v[1] - v[0]` and `v[2] -
    /// v[0]`, not the triangle.
    pub parallelogram: bool,
}

impl TriangleLight {
    /// The point of the light at sample `u` in `[0,1)²`, uniform by area.
    #[inline(always)]
    pub fn point(&self, u: Vec2) -> Vec3 {
        self.point_a(u).into()
    }

    /// [`TriangleLight::point`] in SIMD lanes (`Vec3A`: the same IEEE
    /// operations in the same order, so the same point bit for bit).
    #[inline(always)]
    fn point_a(&self, u: Vec2) -> Vec3A {
        let [a, b, c] = self.v.map(Vec3A::from);
        if self.parallelogram {
            return a + (b - a) * u.x + (c - a) * u.y;
        }
        let [b0, b1, b2] = uniform_triangle(u);
        a * b0 + b * b1 + c * b2
    }

    /// The corners' bounds.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let [a, b, c] = self.v;
        let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
        if self.parallelogram {
            let d = b + c - a;
            (lo.min(d), hi.max(d))
        } else {
            (lo, hi)
        }
    }

    /// Radiance leaving the light toward direction `w` (pointing away from it).
    #[inline]
    pub fn radiance_toward(&self, w: Vec3) -> Rgb {
        self.radiance_at_cos(self.n.dot(w))
    }

    /// [`TriangleLight::radiance_toward`] a direction whose cosine to the
    /// light's normal is `cos`.
    #[inline]
    fn radiance_at_cos(&self, cos: f32) -> Rgb {
        if self.two_sided || cos > 0.0 {
            self.radiance
        } else {
            Rgb::ZERO
        }
    }

    /// Emitted power (flux) in watts, per channel averaged.
    pub fn power(&self) -> f32 {
        let sides = if self.two_sided { 2.0 } else { 1.0 };
        self.radiance.average() * self.area * std::f32::consts::PI * sides
    }
}

/// A sampled point on a light, seen from a reference point. For lights at
/// infinity `p` is a point far along `wi` (beyond the scene) and `n` is zero.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Point on the light.
    pub p: Vec3,
    /// Light normal at `p`.
    pub n: Vec3,
    /// Unit direction from the reference point to `p`.
    pub wi: Vec3,
    /// Distance from the reference point to `p`.
    pub dist: f32,
    /// Radiance arriving along `-wi`.
    pub radiance: Rgb,
    /// Solid-angle pdf, including the probability of choosing this light
    /// (for delta lights: the selection probability alone).
    pub pdf: f32,
    /// Point, spot or distant light: no BSDF sampling can hit it (no MIS).
    pub is_delta: bool,
    /// Index of the sampled light (area triangles, analytic shapes, then the others).
    pub light: u32,
}

/// All lights of a scene with a power-proportional selection distribution.
#[derive(Clone, Debug, Default)]
pub struct LightSet {
    lights: Vec<TriangleLight>,
    /// Emissive analytic shapes (selection index `lights.len() + k`).
    shapes: Vec<ShapeLight>,
    /// Light index of each scene shape that is a [`ShapeLight`], else `u32::MAX`.
    shape_light: Vec<u32>,
    /// Point, spot, distant and infinite lights (selection index
    /// `lights.len() + shapes.len() + k`).
    others: Vec<Light>,
    /// Indices in `others` of the infinite lights.
    infinite: Vec<usize>,
    /// Cumulative distribution over all lights (last entry = 1).
    cdf: Vec<f32>,
    /// Selection probability of each light (triangles first).
    pmf: Vec<f32>,
    /// Length of shadow rays toward lights at infinity (2 × scene diameter).
    far: f32,
    /// Constant alpha of each area light (triangles, then shapes); empty
    /// means all opaque. Light sampling scales by it: a hit on a shape of
    /// alpha `a` is accepted with probability `a`, so both strategies see
    /// `a L` on average (pbrt-v4 masks emission with the same test).
    alpha: Vec<f32>,
    /// Light BVH over the lights with a position (triangles, shapes, point
    /// and spot lights, in selection-index order) for next-event estimation.
    bvh: LightBvh,
    /// Probability that next-event estimation samples the BVH (their share
    /// of the power); distant and infinite lights share the rest by power.
    p_bvh: f32,
    /// Selection index of each BVH light (`bvh` indices are positions in this list).
    bvh_index: Vec<u32>,
    /// For each selection index, its position in the BVH (`u32::MAX` if unbounded).
    in_bvh: Vec<u32>,
    /// Distant and infinite lights: (cumulative probability among them, selection index).
    unbounded: Vec<(f32, u32)>,
    /// Next-event estimation selects by the light BVH (else by power alone).
    use_bvh: bool,
}

impl LightSet {
    /// Collects every emissive triangle and analytic shape of `scene`. Also
    /// returns, for each triangle in shape-major order, its light index or
    /// `u32::MAX` (always `u32::MAX` for the tessellation of an analytic
    /// shape: the analytic surface is the light, see [`LightSet::shape_light`]).
    pub fn from_scene(scene: &Scene) -> (LightSet, Vec<u32>) {
        let mut lights = Vec::new();
        let mut shape_lights = Vec::new();
        let mut shape_light = vec![u32::MAX; scene.shapes.len()];
        let (mut tri_alpha, mut shape_alpha) = (Vec::new(), Vec::new());
        let mut prim_light = Vec::with_capacity(scene.triangle_count());
        for (si, shape) in scene.shapes.iter().enumerate() {
            // pbrt-v4 masks emission where alpha is 0: an invisible shape emits nothing.
            let emission = shape.emission.filter(|e| !e.radiance.is_black() && shape.alpha > 0.0);
            if let Surface::Analytic(q) = &shape.surface {
                prim_light.extend(std::iter::repeat_n(u32::MAX, shape.mesh.len()));
                if let Some(e) = emission {
                    let l = ShapeLight::new(**q, e.radiance, e.two_sided);
                    if l.area > 0.0 && l.area.is_finite() {
                        shape_light[si] = shape_lights.len() as u32;
                        shape_lights.push(l);
                        shape_alpha.push(shape.alpha.min(1.0));
                    }
                }
                continue;
            }
            let Some(e) = emission else {
                prim_light.extend(std::iter::repeat_n(u32::MAX, shape.mesh.len()));
                continue;
            };
            let mut i = 0;
            while i < shape.mesh.len() {
                let (n, area) = shape.mesh.front_normal(i);
                if !(area > 0.0) || n == Vec3::ZERO {
                    prim_light.push(u32::MAX);
                    i += 1;
                    continue;
                }
                let (v, area, is_quad, covered) = match parallelogram(&shape.mesh, i, n, area) {
                    Some((v, area)) => (v, area, true, 2),
                    None => (shape.mesh.triangle(i), area, false, 1),
                };
                prim_light.extend(std::iter::repeat_n(lights.len() as u32, covered));
                lights.push(TriangleLight {
                    v,
                    n,
                    area,
                    radiance: e.radiance,
                    two_sided: e.two_sided,
                    parallelogram: is_quad,
                });
                tri_alpha.push(shape.alpha.min(1.0));
                i += covered;
            }
        }
        let others = scene.lights.iter().map(Light::new).collect();
        let nt = lights.len() as u32;
        for l in &mut shape_light {
            if *l != u32::MAX {
                *l += nt;
            }
        }
        let mut set = LightSet::with_all(lights, shape_lights, others, scene_radius(scene));
        set.shape_light = shape_light;
        if tri_alpha.iter().chain(&shape_alpha).any(|&a| a < 1.0) {
            tri_alpha.extend(shape_alpha);
            set.alpha = tri_alpha;
        }
        (set, prim_light)
    }

    /// Light index of scene shape `shape` when it is an emissive analytic
    /// shape, else `u32::MAX`.
    #[inline]
    pub fn shape_light(&self, shape: usize) -> u32 {
        self.shape_light.get(shape).copied().unwrap_or(u32::MAX)
    }

    /// Builds the selection distribution over area `lights` only.
    pub fn new(lights: Vec<TriangleLight>) -> LightSet {
        LightSet::with_lights(lights, Vec::new(), 1.0)
    }

    /// Builds the selection distribution over area `lights` and `others`;
    /// `radius` is the radius of the scene's bounding sphere (for the power of
    /// distant and infinite lights and the length of their shadow rays).
    pub fn with_lights(lights: Vec<TriangleLight>, others: Vec<Light>, radius: f32) -> LightSet {
        LightSet::with_all(lights, Vec::new(), others, radius)
    }

    /// Like [`LightSet::with_lights`], with emissive analytic shapes too.
    pub fn with_all(lights: Vec<TriangleLight>, shapes: Vec<ShapeLight>, others: Vec<Light>, radius: f32) -> LightSet {
        let radius = if radius > 0.0 && radius.is_finite() { radius } else { 1.0 };
        let powers: Vec<f64> = lights
            .iter()
            .map(|l| l.power() as f64)
            .chain(shapes.iter().map(|l| l.power() as f64))
            .chain(others.iter().map(|l| l.power(radius) as f64))
            .map(|p| if p.is_finite() && p > 0.0 { p } else { 0.0 })
            .collect();
        let total: f64 = powers.iter().sum();
        let mut cdf = Vec::with_capacity(powers.len());
        let mut pmf = Vec::with_capacity(powers.len());
        let mut acc = 0.0f64;
        for &w in &powers {
            let p = if total > 0.0 { w / total } else { 1.0 / powers.len() as f64 };
            acc += p;
            pmf.push(p as f32);
            cdf.push(acc as f32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        let infinite =
            others.iter().enumerate().filter(|(_, l)| matches!(l, Light::Infinite(_))).map(|(k, _)| k).collect();
        // Lights with a position go into the light BVH.
        let mut bounds = Vec::new();
        let mut bvh_index = Vec::new();
        let mut in_bvh = vec![u32::MAX; powers.len()];
        let mut bounded_power = 0.0f64;
        let (nt, ns) = (lights.len(), shapes.len());
        for (i, &w) in powers.iter().enumerate() {
            let phi = w as f32;
            let b = if let Some(l) = lights.get(i) {
                let (lo, hi) = l.bounds();
                Some(LightBounds { lo, hi, phi, w: l.n, cos_theta_o: 1.0, cos_theta_e: 0.0, two_sided: l.two_sided })
            } else if let Some(sl) = shapes.get(i - nt) {
                // Curved emitters: normals in every direction.
                let bb = sl.quadric.world_bounds();
                Some(LightBounds {
                    lo: bb.min,
                    hi: bb.max,
                    phi,
                    w: Vec3::Z,
                    cos_theta_o: -1.0,
                    cos_theta_e: 0.0,
                    two_sided: sl.two_sided,
                })
            } else {
                match &others[i - nt - ns] {
                    Light::Point { p, .. } => Some(LightBounds {
                        lo: *p,
                        hi: *p,
                        phi,
                        w: Vec3::Z,
                        cos_theta_o: -1.0,
                        cos_theta_e: 0.0,
                        two_sided: false,
                    }),
                    Light::Spot { p, axis, cos_start, cos_end, .. } => Some(LightBounds {
                        lo: *p,
                        hi: *p,
                        phi,
                        w: *axis,
                        cos_theta_o: *cos_start,
                        cos_theta_e: (cos_end.clamp(-1.0, 1.0).acos() - cos_start.clamp(-1.0, 1.0).acos()).cos(),
                        two_sided: false,
                    }),
                    _ => None,
                }
            };
            if let Some(b) = b {
                in_bvh[i] = bounds.len() as u32;
                bvh_index.push(i as u32);
                bounds.push(b);
                bounded_power += w;
            }
        }
        let bvh = LightBvh::build(&bounds);
        let unbounded_power: f64 = (0..powers.len()).filter(|&i| in_bvh[i] == u32::MAX).map(|i| powers[i]).sum();
        let n_unbounded = in_bvh.iter().filter(|&&k| k == u32::MAX).count();
        let mut unbounded = Vec::with_capacity(n_unbounded);
        let mut acc = 0.0f64;
        for i in (0..powers.len()).filter(|&i| in_bvh[i] == u32::MAX) {
            acc += if unbounded_power > 0.0 { powers[i] / unbounded_power } else { 1.0 / n_unbounded as f64 };
            unbounded.push((acc as f32, i as u32));
        }
        if let Some(last) = unbounded.last_mut() {
            last.0 = 1.0;
        }
        let p_bvh = if total > 0.0 {
            (bounded_power / total) as f32
        } else if bounds.is_empty() {
            0.0
        } else {
            bounds.len() as f32 / powers.len() as f32
        };
        LightSet {
            lights,
            shapes,
            shape_light: Vec::new(),
            others,
            infinite,
            cdf,
            pmf,
            far: 4.0 * radius,
            alpha: Vec::new(),
            bvh,
            p_bvh,
            bvh_index,
            in_bvh,
            unbounded,
            use_bvh: true,
        }
    }

    /// Number of lights (area triangles, analytic shapes and the others).
    pub fn len(&self) -> usize {
        self.lights.len() + self.shapes.len() + self.others.len()
    }

    /// True when the scene has no lights.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True when some light is at infinity and rays leaving the scene see it.
    pub fn has_environment(&self) -> bool {
        !self.infinite.is_empty()
    }

    /// Radiance arriving along a ray of direction `dir` that leaves the scene.
    pub fn le_escape(&self, dir: Vec3) -> Rgb {
        let mut l = Rgb::ZERO;
        for &k in &self.infinite {
            if let Light::Infinite(env) = &self.others[k] {
                l += env.le(dir);
            }
        }
        l
    }

    /// Solid-angle pdf that [`LightSet::sample`] produces direction `dir`
    /// toward the environment (selection probability included).
    pub fn pdf_escape(&self, dir: Vec3) -> f32 {
        let n = self.lights.len() + self.shapes.len();
        let mut pdf = 0.0;
        for &k in &self.infinite {
            if let Light::Infinite(env) = &self.others[k] {
                pdf += self.pmf[n + k] * env.pdf(dir);
            }
        }
        pdf
    }

    /// Triangle light `i` (`None` for other kinds of light).
    #[inline]
    pub fn get(&self, i: u32) -> Option<&TriangleLight> {
        self.lights.get(i as usize)
    }

    /// Radiance that area light `i` (triangle or analytic shape) emits toward
    /// `w` (pointing away) at a point whose front normal is `n` (used by
    /// analytic shapes; triangles know their own).
    #[inline]
    pub fn emitted(&self, i: u32, n: Vec3, w: Vec3) -> Rgb {
        let i = i as usize;
        if let Some(l) = self.lights.get(i) {
            l.radiance_toward(w)
        } else if let Some(l) = self.shapes.get(i - self.lights.len()) {
            l.radiance_toward(n, w)
        } else {
            Rgb::ZERO
        }
    }

    /// Chooses how next-event estimation selects lights: by the light BVH
    /// (`true`, the default) or by power alone.
    pub fn set_use_bvh(&mut self, use_bvh: bool) {
        self.use_bvh = use_bvh;
    }

    /// Probability of selecting light `i` by power (emission sampling).
    #[inline]
    pub fn pmf(&self, i: u32) -> f32 {
        self.pmf[i as usize]
    }

    /// Probability that next-event estimation at `p_ref` (surface normal
    /// `n_ref`, or zero off surfaces) selects light `i` (light BVH for
    /// lights with a position, power for the others).
    #[inline]
    pub fn pmf_at(&self, i: u32, p_ref: Vec3, n_ref: Vec3) -> f32 {
        if self.len() == 1 {
            return if i == 0 { 1.0 } else { 0.0 };
        }
        if !self.use_bvh {
            return self.pmf.get(i as usize).copied().unwrap_or(0.0);
        }
        match self.in_bvh.get(i as usize) {
            Some(&k) if k != u32::MAX => self.p_bvh * self.bvh.pmf(p_ref, n_ref, k),
            Some(_) => self.pmf[i as usize],
            None => 0.0,
        }
    }

    /// Chooses a light for next-event estimation at `p_ref`: `(index, probability)`.
    #[inline(always)]
    fn select(&self, p_ref: Vec3, n_ref: Vec3, u: f32) -> Option<(usize, f32)> {
        // One light: nothing to choose (the BVH would give it probability 1,
        // or 0 where its importance is 0, and then it sends nothing there).
        if self.len() == 1 {
            return Some((0, 1.0));
        }
        if !self.use_bvh {
            let i = self.cdf.partition_point(|&c| c <= u).min(self.len() - 1);
            return Some((i, self.pmf[i]));
        }
        if u < self.p_bvh {
            let (k, pmf) = self.bvh.sample(p_ref, n_ref, (u / self.p_bvh).min(1.0 - f32::EPSILON / 2.0))?;
            return Some((self.bvh_index[k as usize] as usize, self.p_bvh * pmf));
        }
        // Distant and infinite lights by power.
        let u = ((u - self.p_bvh) / (1.0 - self.p_bvh)).clamp(0.0, 1.0);
        let k = self.unbounded.partition_point(|&(c, _)| c <= u).min(self.unbounded.len().checked_sub(1)?);
        let i = self.unbounded[k].1 as usize;
        Some((i, self.pmf[i]))
    }

    /// The first half of [`LightSet::sample`] for the path tracer's lane
    /// kernel: the chosen light and its selection probability, and when it
    /// is an area triangle or parallelogram, that light with its alpha (the
    /// kernel then samples the point in SIMD lanes, as `sample` does); for
    /// other lights the kernel calls `sample`.
    #[inline(always)]
    pub(crate) fn select_triangle(
        &self,
        p_ref: Vec3,
        n_ref: Vec3,
        u_light: f32,
    ) -> Option<(f32, Option<(&TriangleLight, f32)>)> {
        if self.is_empty() {
            return None;
        }
        let (i, pmf) = self.select(p_ref, n_ref, u_light)?;
        Some((pmf, self.lights.get(i).map(|l| (l, self.alpha.get(i).copied().unwrap_or(1.0)))))
    }

    /// The only light, when there is one and it is an area triangle or
    /// parallelogram, with its alpha: [`LightSet::sample`] then chooses it
    /// with probability 1 everywhere.
    #[inline(always)]
    pub(crate) fn single_triangle(&self) -> Option<(&TriangleLight, f32)> {
        (self.len() == 1).then(|| self.lights.first().map(|l| (l, self.alpha.first().copied().unwrap_or(1.0))))?
    }

    /// Total emitted power of the area lights (triangles and analytic shapes).
    pub fn total_power(&self) -> f32 {
        self.lights.iter().map(|l| l.power()).sum::<f32>() + self.shapes.iter().map(|l| l.power()).sum::<f32>()
    }

    /// Total power of the point, spot, distant and infinite lights (the last
    /// two as `π r² L` over the scene's bounding sphere of radius `r`).
    pub fn other_power(&self) -> f32 {
        let r = self.far / 4.0;
        self.others.iter().map(|l| l.power(r)).sum()
    }

    /// Solid-angle pdf that [`LightSet::sample`] from `p_ref` (normal
    /// `n_ref`, the same as there) produces the point `p` on light `i`.
    #[inline]
    pub fn pdf(&self, i: u32, p_ref: Vec3, n_ref: Vec3, p: Vec3) -> f32 {
        let Some(l) = self.lights.get(i as usize) else {
            return match self.shapes.get(i as usize - self.lights.len()) {
                Some(l) => self.pmf_at(i, p_ref, n_ref) * l.pdf(p_ref, p),
                None => 0.0,
            };
        };
        let d = p - p_ref;
        let dist2 = d.length_squared();
        let cos = l.n.dot(d).abs() / dist2.sqrt();
        if cos <= 0.0 {
            return 0.0;
        }
        self.pmf_at(i, p_ref, n_ref) * dist2 / (cos * l.area)
    }

    /// Chooses a light with `u_light` and a point on it with `u`, for the
    /// shading point `p_ref` with surface normal `n_ref` (zero for a point
    /// off any surface). The light BVH weighs lights by how much they can
    /// light a surface there: by `|cos|` to the normal, either side, as
    /// pbrt-v4's `BVHLightSampler` does, so lights near its horizon are
    /// chosen less often. [`LightSet::pdf`] must get the same normal.
    #[inline(always)]
    pub fn sample(&self, p_ref: Vec3, n_ref: Vec3, u_light: f32, u: Vec2) -> Option<LightSample> {
        if self.is_empty() {
            return None;
        }
        let (i, pmf) = self.select(p_ref, n_ref, u_light)?;
        let Some(l) = self.lights.get(i) else {
            if let Some(sl) = self.shapes.get(i - self.lights.len()) {
                let ss = sl.sample(p_ref, u)?;
                let d = ss.p - p_ref;
                let dist = d.length();
                if !(dist > 0.0) {
                    return None;
                }
                let wi = d / dist;
                let radiance = sl.radiance_toward(ss.n, -wi);
                let pdf = pmf * ss.pdf;
                if radiance.is_black() || !(pdf > 0.0) {
                    return None;
                }
                let radiance = radiance * self.alpha.get(i).copied().unwrap_or(1.0);
                return Some(LightSample {
                    p: ss.p,
                    n: ss.n,
                    wi,
                    dist,
                    radiance,
                    pdf,
                    is_delta: false,
                    light: i as u32,
                });
            }
            let light = &self.others[i - self.lights.len() - self.shapes.len()];
            let inc = light.sample(p_ref, u)?;
            let pdf = pmf * inc.pdf;
            if !(pdf > 0.0) {
                return None;
            }
            let dist = inc.dist.unwrap_or(self.far);
            let p = p_ref + inc.wi * dist;
            return Some(LightSample {
                p,
                n: Vec3::ZERO,
                wi: inc.wi,
                dist,
                radiance: inc.radiance,
                pdf,
                is_delta: light.is_delta(),
                light: i as u32,
            });
        };
        // SIMD lanes, the same operations as scalar code (see `point_a`).
        let p = l.point_a(u);
        let d = p - Vec3A::from(p_ref);
        let dist2 = d.length_squared();
        if !(dist2 > 0.0) {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = d / dist;
        let cos = Vec3A::from(l.n).dot(-wi);
        let radiance = l.radiance_at_cos(cos);
        if radiance.is_black() || cos == 0.0 {
            return None;
        }
        let pdf = pmf * dist2 / (cos.abs() * l.area);
        let radiance = radiance * self.alpha.get(i).copied().unwrap_or(1.0);
        Some(LightSample { p: p.into(), n: l.n, wi: wi.into(), dist, radiance, pdf, is_delta: false, light: i as u32 })
    }
}

/// Triangles `i` and `i + 1` of `mesh` as one parallelogram light: its
/// corners (`TriangleLight::v`) and area, when the two share an edge, face
/// the same way and their four corners form a parallelogram (the fourth
/// corner within 1e-5 of the edge lengths of where it should be): the usual
/// split of a quad. `(n, area)` is triangle `i`'s front normal and area.
/// Sampling the parallelogram by area is sampling the two triangles' union
/// by area, with one light instead of two to choose between.
fn parallelogram(mesh: &crate::geometry::TriangleMesh, i: usize, n: Vec3, area: f32) -> Option<([Vec3; 3], f32)> {
    let (&t, &u) = (mesh.indices.get(i)?, mesh.indices.get(i + 1)?);
    let (n2, a2) = mesh.front_normal(i + 1);
    if !(a2 > 0.0) || n.dot(n2) < 1.0 - 1e-6 {
        return None;
    }
    // The corner of `t` not on the shared edge, and the edge's two ends.
    let shared = |v: u32| u.contains(&v);
    let k = (0..3).find(|&k| !shared(t[k]))?;
    let (p, q) = (t[(k + 1) % 3], t[(k + 2) % 3]);
    if !(shared(p) && shared(q)) {
        return None;
    }
    let s = *u.iter().find(|&&v| v != p && v != q)?;
    let at = |v: u32| mesh.positions.get(v as usize).copied();
    let (r, p, q, s) = (at(t[k])?, at(p)?, at(q)?, at(s)?);
    let tol = 1e-5 * ((p - r).length() + (q - r).length());
    ((s - (p + q - r)).length() <= tol).then_some(([r, p, q], area + a2))
}

fn scene_radius(scene: &Scene) -> f32 {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let mut grow = |p: Vec3| {
        if p.is_finite() {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    };
    for shape in &scene.shapes {
        shape.mesh.positions.iter().for_each(|&p| grow(p));
    }
    let object_bounds: Vec<(Vec3, Vec3)> = scene
        .objects
        .iter()
        .map(|o| {
            let ps = o.shapes.iter().flat_map(|s| s.mesh.positions.iter()).filter(|p| p.is_finite());
            ps.fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), &p| (a.min(p), b.max(p)))
        })
        .collect();
    for inst in &scene.instances {
        let Some(&(a, b)) = object_bounds.get(inst.object) else { continue };
        if a.x > b.x {
            continue;
        }
        for k in 0..8 {
            let c = Vec3::new(
                if k & 1 == 0 { a.x } else { b.x },
                if k & 2 == 0 { a.y } else { b.y },
                if k & 4 == 0 { a.z } else { b.z },
            );
            grow(inst.world_from_object.transform_point3(c));
        }
    }
    if lo.x <= hi.x {
        0.5 * (hi - lo).length()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::TriangleMesh;

    fn mesh(positions: Vec<Vec3>, indices: Vec<[u32; 3]>) -> TriangleMesh {
        TriangleMesh { positions, normals: Vec::new(), uvs: Vec::new(), indices }
    }

    /// The square [0, 2] × [0, 1] at height `z`, facing down, split along a
    /// diagonal (the pbrt/Blender quad split).
    fn quad(z: f32, skew: f32) -> TriangleMesh {
        let p =
            vec![Vec3::new(0.0, 0.0, z), Vec3::new(0.0, 1.0, z), Vec3::new(2.0 + skew, 1.0, z), Vec3::new(2.0, 0.0, z)];
        mesh(p, vec![[0, 1, 2], [0, 2, 3]])
    }

    /// The mesh's first two triangles as a parallelogram light of radiance 1.
    fn quad_light(m: &TriangleMesh) -> Option<TriangleLight> {
        let (n, area) = m.front_normal(0);
        let (v, area) = parallelogram(m, 0, n, area)?;
        Some(TriangleLight { v, n, area, radiance: Rgb::ONE, two_sided: false, parallelogram: true })
    }

    #[test]
    fn quad_halves_are_one_parallelogram_light() {
        let l = quad_light(&quad(1.0, 0.0)).expect("a rectangle split in two");
        assert!((l.area - 2.0).abs() < 1e-6 && (l.n - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6);
        let (lo, hi) = l.bounds();
        assert_eq!((lo, hi), (Vec3::new(0.0, 0.0, 1.0), Vec3::new(2.0, 1.0, 1.0)));
        // A trapezoid is not a parallelogram; nor are triangles without a
        // shared edge, or facing opposite ways.
        assert!(quad_light(&quad(1.0, 0.3)).is_none());
        let mut p = quad(1.0, 0.0).positions;
        p.extend([Vec3::new(5.0, 0.0, 1.0), Vec3::new(5.0, 1.0, 1.0)]);
        let apart = mesh(p, vec![[0, 1, 2], [3, 5, 4]]);
        assert!(quad_light(&apart).is_none());
        let flipped = mesh(quad(1.0, 0.0).positions, vec![[0, 1, 2], [0, 3, 2]]);
        assert!(quad_light(&flipped).is_none());
    }

    /// Next-event estimates of the irradiance under the light, `L cos / pdf`
    /// averaged over a 64 × 64 grid of samples, against the closed form for a
    /// rectangle parallel to a differential area at one of its corners
    /// (Howell's configuration factor C-11): `E = π L F`.
    #[test]
    fn parallelogram_light_gives_the_closed_form_irradiance() {
        let (a, b, c) = (2.0f64, 1.0f64, 1.0f64);
        let (x, y) = (a / c, b / c);
        let f = (x / (1.0 + x * x).sqrt() * (y / (1.0 + x * x).sqrt()).atan()
            + y / (1.0 + y * y).sqrt() * (x / (1.0 + y * y).sqrt()).atan())
            / (2.0 * std::f64::consts::PI);
        let set = LightSet::new(vec![quad_light(&quad(1.0, 0.0)).unwrap()]);
        let n = 64;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for i in 0..n {
            for j in 0..n {
                let u = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                let s = set.sample(Vec3::ZERO, Vec3::Z, 0.5, u).expect("the light faces the point");
                let pdf = set.pdf(0, Vec3::ZERO, Vec3::Z, s.p);
                assert!((pdf - s.pdf).abs() <= 1e-4 * s.pdf, "pdf {pdf} against {}", s.pdf);
                let e = (s.radiance.r * s.wi.z / s.pdf) as f64;
                (sum, sum2) = (sum + e, sum2 + e * e);
            }
        }
        let m = (n * n) as f64;
        let (mean, var) = (sum / m, sum2 / m - (sum / m).powi(2));
        // Stratified samples: the error is below the independent-sample
        // standard error, so four of those is a safe bound.
        let tol = 4.0 * (var / m).sqrt();
        let exact = std::f64::consts::PI * f;
        assert!((mean - exact).abs() < tol, "E = {mean} against {exact} ± {tol}");
    }

    /// A small triangle light at `c` facing the origin.
    fn facing_origin(c: Vec3) -> TriangleLight {
        let n = -c.normalize();
        let t = n.any_orthonormal_vector();
        let b = n.cross(t);
        let v = [c, c + 0.1 * t, c + 0.1 * b];
        let area = 0.5 * (v[1] - v[0]).cross(v[2] - v[0]).length();
        TriangleLight { v, n, area, radiance: Rgb::ONE, two_sided: false, parallelogram: false }
    }

    /// Irradiance at the origin of an upward surface from a cluster of 8
    /// lights overhead and one of 8 near its horizon (3° up), both at
    /// distance 10: given the surface normal, the light BVH picks the
    /// grazing lights, which contribute little (cos 87°), less often. Same
    /// mean (5 standard errors), and less than a quarter of the variance
    /// without the normal (which picks both clusters equally: about 0.9 c²
    /// against a few per cent of that when the probabilities follow the
    /// cosine).
    #[test]
    fn receiver_normal_lowers_next_event_variance() {
        let el = 3f32.to_radians();
        let grazing = 10.0 * Vec3::new(el.cos(), 0.0, el.sin());
        let lights: Vec<TriangleLight> = (0..8)
            .flat_map(|k| {
                let d = Vec3::new(0.0, 0.1 * k as f32 - 0.35, 0.0);
                [facing_origin(Vec3::new(0.0, 0.0, 10.0) + d), facing_origin(grazing + d)]
            })
            .collect();
        let set = LightSet::new(lights);
        let estimate = |n: Vec3| {
            let (mut sum, mut sum2, mut m) = (0.0f64, 0.0f64, 0.0f64);
            for i in 0..4096u32 {
                let h = |k: u32| {
                    ((i.wrapping_mul(0x9e37_79b9) ^ k).wrapping_mul(0x85eb_ca6b) >> 8) as f32 / (1 << 24) as f32
                };
                let u_light = (i as f32 + 0.5) / 4096.0;
                let e = match set.sample(Vec3::ZERO, n, u_light, Vec2::new(h(1), h(2))) {
                    Some(s) => {
                        assert!((set.pdf(s.light, Vec3::ZERO, n, s.p) - s.pdf).abs() <= 1e-3 * s.pdf);
                        (s.radiance.r * s.wi.z.max(0.0) / s.pdf) as f64
                    }
                    None => 0.0,
                };
                (sum, sum2, m) = (sum + e, sum2 + e * e, m + 1.0);
            }
            let mean = sum / m;
            (mean, sum2 / m - mean * mean, m)
        };
        let (m0, v0, n0) = estimate(Vec3::ZERO);
        let (m1, v1, n1) = estimate(Vec3::Z);
        eprintln!("without the normal: mean {m0:.6e} variance {v0:.3e}; with it: {m1:.6e}, {v1:.3e}");
        let tol = 5.0 * (v0 / n0 + v1 / n1).sqrt();
        assert!((m0 - m1).abs() < tol, "means {m0} and {m1} differ by more than {tol}");
        assert!(v1 < 0.25 * v0, "variance with the normal {v1}, without {v0}");
    }
}
