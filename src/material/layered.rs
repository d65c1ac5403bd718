//! pbrt-v4 `coateddiffuse` and `coatedconductor`: `LayeredBxDF<DielectricBxDF,
//! DiffuseBxDF | ConductorBxDF, twoSided = true>` — a dielectric coating over
//! a Lambertian or conductor base with an optional homogeneous medium
//! (albedo, Henyey–Greenstein `g`) between them.
//!
//! As in pbrt-v4, `eval`, `sample` and `pdf` are stochastic estimates (random
//! walks through the layers, `nsamples` of them), made deterministic by
//! seeding their generator with hashes of the directions (and, for `sample`,
//! of the sample values). `sample`'s weight is unbiased for `f cos / p` of
//! the walk; its `pdf` is pbrt's approximate [`pdf`](Layered::pdf),
//! meant for MIS only (pbrt's `pdfIsProportional`).

use super::bsdf::{BsdfFlags, BsdfSample};
use super::conductor::RoughConductor;
use super::dielectric::Dielectric;
use super::fresnel::{fr_dielectric, reflect, refract};
use super::hash::{hash_floats, hash_vec3, HashRng};
use crate::math::sampling::{cosine_hemisphere, power_heuristic};
use crate::math::{Frame, Vec2, Vec3};
use crate::spectrum::Rgb;
use std::f32::consts::{FRAC_1_PI, PI};

/// The bottom layer of a [`Layered`] BSDF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LayerBase {
    /// Lambertian of this reflectance (pbrt `coateddiffuse` `reflectance`).
    Diffuse(Rgb),
    /// A conductor (pbrt `coatedconductor`; its index relative to the coat).
    Conductor(RoughConductor),
}

/// A layered BSDF's parameters (already evaluated at a point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layered {
    /// The coating (pbrt `eta`, roughness).
    pub coat: Dielectric,
    /// The base.
    pub base: LayerBase,
    /// Layer thickness (pbrt `thickness`, in units of the medium's mean free path).
    pub thickness: f32,
    /// Single-scattering albedo of the medium (pbrt `albedo`; 0 = no medium).
    pub albedo: Rgb,
    /// Henyey–Greenstein asymmetry (pbrt `g`).
    pub g: f32,
    /// Longest random walk (pbrt `maxdepth`).
    pub max_depth: u32,
    /// Walks per estimate (pbrt `nsamples`).
    pub n_samples: u32,
}

/// Radiance or importance transport (pbrt `TransportMode`): only changes the
/// `1/η²` factor of dielectric transmission.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Radiance,
    Importance,
}

/// Which lobes a restricted sample may choose (pbrt `BxDFReflTransFlags`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Lobes {
    Reflection,
    Transmission,
    All,
}

impl Lobes {
    fn refl(self) -> bool {
        self != Lobes::Transmission
    }
    fn trans(self) -> bool {
        self != Lobes::Reflection
    }
}

/// The top or the bottom interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Top,
    Bottom,
}

/// A sampled interface direction: BSDF value (not weight), direction, pdf.
#[derive(Clone, Copy, Debug)]
struct Lobe {
    f: Rgb,
    wi: Vec3,
    pdf: f32,
    specular: bool,
    transmission: bool,
}

impl Lobe {
    /// pbrt's validity test after every interface sample.
    fn ok(&self) -> bool {
        !self.f.is_black() && self.pdf > 0.0 && self.wi.z != 0.0
    }
}

/// Layer transmittance `exp(−|dz / cos θ|)`.
#[inline]
fn tr(dz: f32, w: Vec3) -> f32 {
    if dz.abs() <= f32::MIN_POSITIVE {
        1.0
    } else {
        (-(dz / w.z).abs()).exp()
    }
}

/// Henyey–Greenstein phase function in pbrt's convention (both directions
/// point away from the scattering point: `g > 0` favours `wi ≈ −wo`).
fn hg(cos: f32, g: f32) -> f32 {
    let denom = 1.0 + g * g + 2.0 * g * cos;
    (1.0 - g * g) / (4.0 * PI * denom * denom.max(0.0).sqrt())
}

/// Samples the HG phase function: `(wi, p = pdf)`.
fn sample_hg(wo: Vec3, g: f32, u: Vec2) -> (Vec3, f32) {
    let cos = if g.abs() < 1e-3 {
        1.0 - 2.0 * u.x
    } else {
        -1.0 / (2.0 * g) * (1.0 + g * g - ((1.0 - g * g) / (1.0 + g - 2.0 * g * u.x)).powi(2))
    }
    .clamp(-1.0, 1.0);
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    let wi = Frame::from_normal(wo).to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos));
    (wi, hg(cos, g))
}

impl Layered {
    /// Lobe kinds (pbrt `LayeredBxDF::Flags`): reflection, diffuse when the
    /// base or the medium scatters, specular when the coat is smooth.
    pub fn flags(&self) -> BsdfFlags {
        let mut f = BsdfFlags::REFLECTION;
        if self.coat.distrib.effectively_smooth() || self.coat.eta == 1.0 {
            f = f | BsdfFlags::SPECULAR;
        }
        let diffuse_base = matches!(self.base, LayerBase::Diffuse(r) if !r.is_black());
        if diffuse_base || !self.albedo.is_black() {
            f = f | BsdfFlags::DIFFUSE;
        } else if !self.is_smooth_coat() || !self.is_specular(Side::Bottom) {
            f = f | BsdfFlags::GLOSSY;
        }
        f
    }

    fn is_smooth_coat(&self) -> bool {
        self.coat.eta == 1.0 || self.coat.distrib.effectively_smooth()
    }

    fn is_specular(&self, side: Side) -> bool {
        match side {
            Side::Top => self.is_smooth_coat(),
            Side::Bottom => matches!(self.base, LayerBase::Conductor(c) if c.distrib.effectively_smooth()),
        }
    }

    // ---- the two interfaces --------------------------------------------

    fn iface_f(&self, side: Side, wo: Vec3, wi: Vec3, mode: Mode) -> Rgb {
        match side {
            Side::Bottom => match self.base {
                LayerBase::Diffuse(r) if wo.z * wi.z > 0.0 => r * FRAC_1_PI,
                LayerBase::Diffuse(_) => Rgb::ZERO,
                LayerBase::Conductor(c) => c.eval(wo, wi),
            },
            Side::Top => {
                let f = self.coat.eval(wo, wi);
                if mode == Mode::Importance && wo.z * wi.z < 0.0 {
                    let etap = if wo.z > 0.0 { self.coat.eta } else { 1.0 / self.coat.eta };
                    f * (etap * etap)
                } else {
                    f
                }
            }
        }
    }

    fn iface_pdf(&self, side: Side, wo: Vec3, wi: Vec3, lobes: Lobes) -> f32 {
        match side {
            Side::Bottom => match self.base {
                LayerBase::Diffuse(_) if lobes.refl() && wo.z * wi.z > 0.0 => wi.z.abs() * FRAC_1_PI,
                LayerBase::Diffuse(_) => 0.0,
                LayerBase::Conductor(c) if lobes.refl() => c.pdf(wo, wi),
                LayerBase::Conductor(_) => 0.0,
            },
            Side::Top => self.coat_pdf(wo, wi, lobes),
        }
    }

    fn iface_sample(&self, side: Side, wo: Vec3, uc: f32, u: Vec2, mode: Mode, lobes: Lobes) -> Option<Lobe> {
        match side {
            Side::Bottom => {
                if !lobes.refl() || wo.z == 0.0 {
                    return None;
                }
                let r = match self.base {
                    LayerBase::Diffuse(r) => r,
                    LayerBase::Conductor(c) => {
                        let s = c.sample(wo, uc, u)?;
                        if s.wi.z == 0.0 {
                            return None;
                        }
                        // BSDF value back from the weight f |cos| / pdf.
                        let f = s.weight * (s.pdf / s.wi.z.abs());
                        return Some(Lobe { f, wi: s.wi, pdf: s.pdf, specular: s.specular, transmission: false });
                    }
                };
                let mut wi = cosine_hemisphere(u);
                if wo.z < 0.0 {
                    wi.z = -wi.z;
                }
                let pdf = wi.z.abs() * FRAC_1_PI;
                let f = r * FRAC_1_PI;
                Some(Lobe { f, wi, pdf, specular: false, transmission: false })
            }
            Side::Top => self.coat_sample(wo, uc, u, mode, lobes),
        }
    }

    /// pbrt `DielectricBxDF::Sample_f` with lobe restriction and transport mode.
    fn coat_sample(&self, wo: Vec3, uc: f32, u: Vec2, mode: Mode, lobes: Lobes) -> Option<Lobe> {
        let (eta, d) = (self.coat.eta, &self.coat.distrib);
        if wo.z == 0.0 {
            return None;
        }
        let radiance = |ft: f32, etap: f32| if mode == Mode::Radiance { ft / (etap * etap) } else { ft };
        if self.is_smooth_coat() {
            let r = fr_dielectric(wo.z, eta);
            let (pr, pt) = (if lobes.refl() { r } else { 0.0 }, if lobes.trans() { 1.0 - r } else { 0.0 });
            if pr + pt == 0.0 {
                return None;
            }
            if uc < pr / (pr + pt) {
                let wi = Vec3::new(-wo.x, -wo.y, wo.z);
                let f = Rgb::splat(r / wi.z.abs());
                return Some(Lobe { f, wi, pdf: pr / (pr + pt), specular: true, transmission: false });
            }
            let (wi, etap) = refract(wo, Vec3::Z, eta)?;
            if wi.z == 0.0 {
                return None;
            }
            let f = Rgb::splat(radiance((1.0 - r) / wi.z.abs(), etap));
            return Some(Lobe { f, wi, pdf: pt / (pr + pt), specular: true, transmission: true });
        }
        let wm = d.sample_wm(wo, u);
        let r = fr_dielectric(wo.dot(wm), eta);
        let (pr, pt) = (if lobes.refl() { r } else { 0.0 }, if lobes.trans() { 1.0 - r } else { 0.0 });
        if pr + pt == 0.0 {
            return None;
        }
        if uc < pr / (pr + pt) {
            let wi = reflect(wo, wm);
            if wo.z * wi.z <= 0.0 {
                return None;
            }
            let pdf = d.pdf(wo, wm) / (4.0 * wo.dot(wm).abs()) * pr / (pr + pt);
            let f = d.d(wm) * d.g(wo, wi) * r / (4.0 * wi.z * wo.z).abs();
            return Some(Lobe { f: Rgb::splat(f), wi, pdf, specular: false, transmission: false });
        }
        let (wi, etap) = refract(wo, wm, eta)?;
        if wo.z * wi.z >= 0.0 || wi.z == 0.0 {
            return None;
        }
        let denom = (wi.dot(wm) + wo.dot(wm) / etap).powi(2);
        let pdf = d.pdf(wo, wm) * (wi.dot(wm).abs() / denom) * pt / (pr + pt);
        let ft = (1.0 - r) * d.d(wm) * d.g(wo, wi) * (wi.dot(wm) * wo.dot(wm) / (wi.z * wo.z * denom)).abs();
        Some(Lobe { f: Rgb::splat(radiance(ft, etap)), wi, pdf, specular: false, transmission: true })
    }

    /// pbrt `DielectricBxDF::PDF` with lobe restriction.
    fn coat_pdf(&self, wo: Vec3, wi: Vec3, lobes: Lobes) -> f32 {
        if self.is_smooth_coat() {
            return 0.0;
        }
        let full = self.coat.pdf(wo, wi);
        if lobes == Lobes::All || full == 0.0 {
            return full;
        }
        // Re-weight the chosen lobe: pbrt's pr/(pr+pt) with the other set to 0.
        let reflect = wo.z * wi.z > 0.0;
        if reflect != lobes.refl() || (!reflect && !lobes.trans()) {
            return 0.0;
        }
        let etap = if reflect {
            1.0
        } else if wo.z > 0.0 {
            self.coat.eta
        } else {
            1.0 / self.coat.eta
        };
        let mut wm = (wi * etap + wo).normalize_or_zero();
        if wm.z < 0.0 {
            wm = -wm;
        }
        let r = fr_dielectric(wo.dot(wm), self.coat.eta);
        let p_lobe = if reflect { r } else { 1.0 - r };
        if p_lobe <= 0.0 {
            0.0
        } else {
            full / p_lobe
        }
    }

    // ---- the layered estimates --------------------------------------------

    /// `f(wo, wi)` (stochastic, deterministic per direction pair).
    ///
    /// One deliberate deviation from pbrt-v4: where a walk direction could
    /// also have come from the presampled exit direction `wis`, pbrt weights
    /// it with the exit interface's pdf of the *reverse* direction
    /// (`PDF(-w, wi)`), so the two MIS weights of one path do not sum to one
    /// and rough coats come out too dark (about 7 % at roughness 0.3 in
    /// `tests/bsdf.rs`). We use the density with which `wis` is actually
    /// sampled (`PDF(wi, -w)`), which makes the estimate unbiased.
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Rgb {
        let (wo, wi) = if wo.z < 0.0 { (-wo, -wi) } else { (wo, wi) };
        let same = wo.z * wi.z > 0.0;
        // Entered at the top (two-sided); exit at the top for reflection.
        let (exit, non_exit) = if same { (Side::Top, Side::Bottom) } else { (Side::Bottom, Side::Top) };
        let exit_z = if same { self.thickness } else { 0.0 };
        let n = self.n_samples.max(1);
        let mut f = if same { self.iface_f(Side::Top, wo, wi, Mode::Radiance) * n as f32 } else { Rgb::ZERO };
        let mut rng = HashRng::new(hash_vec3(wo), hash_vec3(wi));
        let mut r = move || rng.uniform();
        let has_medium = !self.albedo.is_black();
        for _ in 0..n {
            let Some(wos) =
                self.iface_sample(Side::Top, wo, r(), Vec2::new(r(), r()), Mode::Radiance, Lobes::Transmission)
            else {
                continue;
            };
            if !wos.ok() {
                continue;
            }
            let Some(wis) =
                self.iface_sample(exit, wi, r(), Vec2::new(r(), r()), Mode::Importance, Lobes::Transmission)
            else {
                continue;
            };
            if !wis.ok() {
                continue;
            }
            let mut beta = wos.f * (wos.wi.z.abs() / wos.pdf);
            let mut z = self.thickness;
            let mut w = wos.wi;
            for depth in 0..self.max_depth {
                if depth > 3 && beta.max_component() < 0.25 {
                    let q = (1.0 - beta.max_component()).max(0.0);
                    if r() < q {
                        break;
                    }
                    beta *= 1.0 / (1.0 - q);
                }
                if !has_medium {
                    z = if z == self.thickness { 0.0 } else { self.thickness };
                    beta *= tr(self.thickness, w);
                } else {
                    let dz = -(1.0 - r()).ln() * w.z.abs();
                    let zp = if w.z > 0.0 { z + dz } else { z - dz };
                    if 0.0 < zp && zp < self.thickness {
                        // Scattering in the medium: NEE through the exit along wis.
                        let mut wt = 1.0;
                        if !self.is_specular(exit) {
                            wt = power_heuristic(wis.pdf, hg((-w).dot(-wis.wi), self.g));
                        }
                        f += beta
                            * self.albedo
                            * wis.f
                            * (hg((-w).dot(-wis.wi), self.g) * wt * tr(zp - exit_z, wis.wi) / wis.pdf);
                        let (pwi, pp) = sample_hg(-w, self.g, Vec2::new(r(), r()));
                        if pp == 0.0 || pwi.z == 0.0 {
                            continue;
                        }
                        // p / pdf = 1 for exact HG sampling.
                        beta *= self.albedo;
                        w = pwi;
                        z = zp;
                        if ((z < exit_z && w.z > 0.0) || (z > exit_z && w.z < 0.0)) && !self.is_specular(exit) {
                            let f_exit = self.iface_f(exit, -w, wi, Mode::Radiance);
                            if !f_exit.is_black() {
                                // Density with which `wis` picks this direction (see `eval`).
                                let exit_pdf = self.iface_pdf(exit, wi, -w, Lobes::Transmission);
                                let wt = power_heuristic(pp, exit_pdf);
                                f += beta * f_exit * (tr(zp - exit_z, pwi) * wt);
                            }
                        }
                        continue;
                    }
                    z = zp.clamp(0.0, self.thickness);
                }
                if z == exit_z {
                    let Some(bs) =
                        self.iface_sample(exit, -w, r(), Vec2::new(r(), r()), Mode::Radiance, Lobes::Reflection)
                    else {
                        break;
                    };
                    if !bs.ok() {
                        break;
                    }
                    beta *= bs.f * (bs.wi.z.abs() / bs.pdf);
                    w = bs.wi;
                } else {
                    if !self.is_specular(non_exit) {
                        let mut wt = 1.0;
                        if !self.is_specular(exit) {
                            wt = power_heuristic(wis.pdf, self.iface_pdf(non_exit, -w, -wis.wi, Lobes::All));
                        }
                        f += beta
                            * self.iface_f(non_exit, -w, -wis.wi, Mode::Radiance)
                            * wis.f
                            * (wis.wi.z.abs() * wt * tr(self.thickness, wis.wi) / wis.pdf);
                    }
                    let Some(bs) =
                        self.iface_sample(non_exit, -w, r(), Vec2::new(r(), r()), Mode::Radiance, Lobes::Reflection)
                    else {
                        break;
                    };
                    if !bs.ok() {
                        break;
                    }
                    beta *= bs.f * (bs.wi.z.abs() / bs.pdf);
                    w = bs.wi;
                    if !self.is_specular(exit) {
                        let f_exit = self.iface_f(exit, -w, wi, Mode::Radiance);
                        if !f_exit.is_black() {
                            let mut wt = 1.0;
                            if !self.is_specular(non_exit) {
                                let exit_pdf = self.iface_pdf(exit, wi, -w, Lobes::Transmission);
                                wt = power_heuristic(bs.pdf, exit_pdf);
                            }
                            f += beta * f_exit * (tr(self.thickness, bs.wi) * wt);
                        }
                    }
                }
            }
        }
        let f = f * (1.0 / n as f32);
        if f.is_finite() {
            f
        } else {
            Rgb::ZERO
        }
    }

    /// pbrt's approximate pdf of [`sample`](Self::sample) (stochastic;
    /// a 10 % uniform-sphere mixture keeps it positive), for MIS.
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let (wo, wi) = if wo.z < 0.0 { (-wo, -wi) } else { (wo, wi) };
        let mut rng = HashRng::new(hash_vec3(wi), hash_vec3(wo));
        let mut r = move || rng.uniform();
        let n = self.n_samples.max(1);
        let same = wo.z * wi.z > 0.0;
        let mut sum = 0.0;
        if same {
            sum += n as f32 * self.iface_pdf(Side::Top, wo, wi, Lobes::Reflection);
            for _ in 0..n {
                let (t, ri) = (Side::Top, Side::Bottom);
                let wos = self.iface_sample(t, wo, r(), Vec2::new(r(), r()), Mode::Radiance, Lobes::Transmission);
                let wis = self.iface_sample(t, wi, r(), Vec2::new(r(), r()), Mode::Importance, Lobes::Transmission);
                let (Some(wos), Some(wis)) = (wos, wis) else { continue };
                if wos.f.is_black() || !(wos.pdf > 0.0) || wis.f.is_black() || !(wis.pdf > 0.0) {
                    continue;
                }
                if self.is_specular(t) {
                    sum += self.iface_pdf(ri, -wos.wi, -wis.wi, Lobes::All);
                } else {
                    let rs = self.iface_sample(ri, -wos.wi, r(), Vec2::new(r(), r()), Mode::Radiance, Lobes::All);
                    let Some(rs) = rs else { continue };
                    if rs.f.is_black() || !(rs.pdf > 0.0) {
                        continue;
                    }
                    let r_pdf = self.iface_pdf(ri, -wos.wi, -wis.wi, Lobes::All);
                    sum += power_heuristic(wis.pdf, r_pdf) * r_pdf;
                    let t_pdf = self.iface_pdf(t, -rs.wi, wi, Lobes::All);
                    sum += power_heuristic(rs.pdf, t_pdf) * t_pdf;
                }
            }
        }
        // The base does not transmit: no TT term.
        let p = 0.1 / (4.0 * PI) + 0.9 * sum / n as f32;
        if p.is_finite() {
            p
        } else {
            0.1 / (4.0 * PI)
        }
    }

    /// Samples a random walk through the layers. The weight is `f cos / p`
    /// of the walk; `pdf` is the Dirac probability for a specular path, else
    /// [`pdf`](Self::pdf) (for MIS).
    pub fn sample(&self, wo_in: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        let flip = wo_in.z < 0.0;
        let wo = if flip { -wo_in } else { wo_in };
        let unflip = |w: Vec3| if flip { -w } else { w };
        let bs = self.iface_sample(Side::Top, wo, uc, u, Mode::Radiance, Lobes::All)?;
        if !bs.ok() {
            return None;
        }
        if !bs.transmission {
            let wi = unflip(bs.wi);
            let weight = bs.f * (bs.wi.z.abs() / bs.pdf);
            let pdf = if bs.specular { bs.pdf } else { self.pdf(wo_in, wi) };
            return Some(BsdfSample::reflection(wi, weight, pdf, bs.specular));
        }
        let mut w = bs.wi;
        let mut specular_path = bs.specular;
        let mut rng = HashRng::new(hash_vec3(wo), hash_floats(&[uc, u.x, u.y]));
        let mut r = move || rng.uniform();
        let mut f = bs.f * bs.wi.z.abs();
        let mut pdf = bs.pdf;
        let mut z = self.thickness;
        let has_medium = !self.albedo.is_black();
        for depth in 0..self.max_depth {
            let rr_beta = f.max_component() / pdf;
            if depth > 3 && rr_beta < 0.25 {
                let q = (1.0 - rr_beta).max(0.0);
                if r() < q {
                    return None;
                }
                pdf *= 1.0 - q;
            }
            if w.z == 0.0 {
                return None;
            }
            if has_medium {
                let dz = -(1.0 - r()).ln() * w.z.abs();
                let zp = if w.z > 0.0 { z + dz } else { z - dz };
                if zp == z {
                    return None;
                }
                if 0.0 < zp && zp < self.thickness {
                    let (pwi, pp) = sample_hg(-w, self.g, Vec2::new(r(), r()));
                    if pp == 0.0 || pwi.z == 0.0 {
                        return None;
                    }
                    f *= self.albedo * pp;
                    pdf *= pp;
                    specular_path = false;
                    w = pwi;
                    z = zp;
                    continue;
                }
                z = zp.clamp(0.0, self.thickness);
            } else {
                z = if z == self.thickness { 0.0 } else { self.thickness };
                f *= tr(self.thickness, w);
            }
            let side = if z == 0.0 { Side::Bottom } else { Side::Top };
            let bs = self.iface_sample(side, -w, r(), Vec2::new(r(), r()), Mode::Radiance, Lobes::All)?;
            if !bs.ok() {
                return None;
            }
            f *= bs.f;
            pdf *= bs.pdf;
            specular_path &= bs.specular;
            w = bs.wi;
            if bs.transmission {
                let wi = unflip(w);
                let reflection = wo.z * w.z > 0.0;
                let weight = f * (w.z.abs() / pdf);
                if !weight.is_finite() {
                    return None;
                }
                let pdf = if specular_path { pdf } else { self.pdf(wo_in, wi) };
                return Some(BsdfSample {
                    wi,
                    weight,
                    pdf,
                    specular: specular_path,
                    transmission: !reflection,
                    eta: 1.0,
                });
            }
            f *= bs.wi.z.abs();
        }
        None
    }

    /// Hemispherical–hemispherical albedo (cosine-weighted over `wo`),
    /// estimated deterministically with stratified samples: the diffuse
    /// reflectance radiosity uses.
    pub fn albedo_estimate(&self) -> Rgb {
        let n = 32u32;
        let mut sum = Rgb::ZERO;
        let mut rng = HashRng::new(0x5EED, 0xA1BE);
        for i in 0..n {
            for j in 0..n {
                let uo = Vec2::new((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
                let wo = cosine_hemisphere(uo);
                if wo.z <= 0.0 {
                    continue;
                }
                if let Some(s) = self.sample(wo, rng.uniform(), Vec2::new(rng.uniform(), rng.uniform())) {
                    if s.wi.z > 0.0 {
                        sum += s.weight;
                    }
                }
            }
        }
        let a = sum * (1.0 / (n * n) as f32);
        Rgb::new(a.r.clamp(0.0, 1.0), a.g.clamp(0.0, 1.0), a.b.clamp(0.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coated(alpha: f32) -> Layered {
        Layered {
            coat: Dielectric::new(1.5, alpha, alpha),
            base: LayerBase::Diffuse(Rgb::splat(0.8)),
            thickness: 0.01,
            albedo: Rgb::ZERO,
            g: 0.0,
            max_depth: 10,
            n_samples: 1,
        }
    }

    #[test]
    fn deterministic_and_reflective() {
        let b = coated(0.3);
        let (wo, wi) = (Vec3::new(0.3, 0.1, 0.9).normalize(), Vec3::new(-0.4, 0.2, 0.8).normalize());
        assert_eq!(b.eval(wo, wi), b.eval(wo, wi));
        assert_eq!(b.pdf(wo, wi), b.pdf(wo, wi));
        assert!(b.eval(wo, wi).g > 0.0 && b.pdf(wo, wi) > 0.0);
        assert!(b.eval(wo, -wi).is_black());
        assert!(b.flags().is_non_specular() && !b.flags().is_transmissive());
        let s = b.sample(wo, 0.5, Vec2::new(0.3, 0.7));
        assert_eq!(s.map(|s| s.wi), b.sample(wo, 0.5, Vec2::new(0.3, 0.7)).map(|s| s.wi));
    }

    #[test]
    fn hg_is_normalised_and_sampled_exactly() {
        let wo = Vec3::new(0.2, -0.3, 0.9).normalize();
        for g in [0.0f32, 0.5, -0.7] {
            let (wi, p) = sample_hg(wo, g, Vec2::new(0.3, 0.8));
            assert!((p - hg(wo.dot(wi), g)).abs() < 1e-4 * p.max(1.0), "{p}");
            let n = 400;
            let mut s = 0.0f64;
            for i in 0..n {
                let cos = -1.0 + 2.0 * (i as f32 + 0.5) / n as f32;
                s += hg(cos, g) as f64 * 2.0 * std::f64::consts::PI * 2.0 / n as f64;
            }
            assert!((s - 1.0).abs() < 1e-3, "g={g}: {s}");
        }
    }
}
