//! Statistical and physical tests of the BSDFs in `eclat::material`:
//! chi-square goodness of fit of `sample` against `pdf` (as pbrt-v4's and
//! Mitsuba's BSDF tests), white furnaces, reciprocity and Fresnel values.

use eclat::material::fresnel::{fr_complex, fr_complex_rgb, fr_dielectric, fr_dielectric_polarized};
use eclat::material::{
    BsdfSample, Dielectric, DiffuseTransmission, LayerBase, Layered, RoughConductor, ThinDielectric,
};
use eclat::math::{Vec2, Vec3};
use eclat::spectrum::Rgb;
use std::f64::consts::PI;

/// SplitMix64: a tiny deterministic generator for the tests.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn vec2(&mut self) -> Vec2 {
        Vec2::new(self.f32(), self.f32())
    }
}

/// The BSDFs under test, behind one interface.
#[derive(Clone, Copy, Debug)]
enum B {
    Conductor(RoughConductor),
    Dielectric(Dielectric),
    DiffTrans(DiffuseTransmission),
}

impl B {
    fn eval(&self, wo: Vec3, wi: Vec3) -> Rgb {
        match self {
            B::Conductor(b) => b.eval(wo, wi),
            B::Dielectric(b) => b.eval(wo, wi),
            B::DiffTrans(b) => b.eval(wo, wi),
        }
    }
    fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            B::Conductor(b) => b.pdf(wo, wi),
            B::Dielectric(b) => b.pdf(wo, wi),
            B::DiffTrans(b) => b.pdf(wo, wi),
        }
    }
    fn sample(&self, wo: Vec3, uc: f32, u: Vec2) -> Option<BsdfSample> {
        match self {
            B::Conductor(b) => b.sample(wo, uc, u),
            B::Dielectric(b) => b.sample(wo, uc, u),
            B::DiffTrans(b) => b.sample(wo, uc, u),
        }
    }
}

/// Unit direction from spherical angles.
fn dir(theta: f64, phi: f64) -> Vec3 {
    Vec3::new((theta.sin() * phi.cos()) as f32, (theta.sin() * phi.sin()) as f32, theta.cos() as f32)
}

const THETA_BINS: usize = 10;
const PHI_BINS: usize = 20;
/// Midpoint sub-samples per bin and dimension for the expected counts.
const SUB: usize = 64;
const SAMPLES: usize = 100_000;

fn bin_of(w: Vec3) -> usize {
    let theta = (w.z as f64).clamp(-1.0, 1.0).acos();
    let mut phi = (w.y as f64).atan2(w.x as f64);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let t = ((theta / PI * THETA_BINS as f64) as usize).min(THETA_BINS - 1);
    let p = ((phi / (2.0 * PI) * PHI_BINS as f64) as usize).min(PHI_BINS - 1);
    t * PHI_BINS + p
}

/// Upper `alpha` quantile of the chi-square distribution with `dof` degrees
/// of freedom (Wilson–Hilferty), for `z` the matching standard-normal quantile.
fn chi2_quantile(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    dof * (1.0 - a + z * a.sqrt()).powi(3)
}
/// Standard-normal upper quantile for significance 1e-3.
const Z_1E3: f64 = 3.090_232_306;

/// Pearson's statistic with pbrt-v4's pooling of cells whose expected count
/// is below 5; returns `(statistic, dof)` or an error for counts in cells of
/// zero expectation.
fn chi2_statistic(obs: &[f64], exp: &[f64]) -> Result<(f64, usize), String> {
    let mut idx: Vec<usize> = (0..obs.len()).collect();
    idx.sort_by(|&a, &b| exp[a].partial_cmp(&exp[b]).unwrap());
    let (mut pooled_obs, mut pooled_exp, mut chsq, mut cells) = (0.0, 0.0, 0.0, 0usize);
    for &i in &idx {
        if exp[i] == 0.0 {
            if obs[i] > SAMPLES as f64 * 1e-5 {
                return Err(format!("{} samples in cell {i} of zero expected count", obs[i]));
            }
        } else if exp[i] < 5.0 || (pooled_exp > 0.0 && pooled_exp < 5.0) {
            pooled_obs += obs[i];
            pooled_exp += exp[i];
        } else {
            chsq += (obs[i] - exp[i]).powi(2) / exp[i];
            cells += 1;
        }
    }
    if pooled_exp > 0.0 {
        chsq += (pooled_obs - pooled_exp).powi(2) / pooled_exp;
        cells += 1;
    }
    Ok((chsq, cells.saturating_sub(1)))
}

/// Chi-square test of `b.sample(wo, ..)` against `b.pdf(wo, ..)`: the sphere
/// is split into θ×φ cells plus one "no sample" cell (expected `1 − ∫pdf`).
fn chi2_test(name: &str, b: B, wo: Vec3, seed: u64) {
    let wo = wo.normalize();
    let mut obs = vec![0.0f64; THETA_BINS * PHI_BINS + 1];
    let mut rng = Rng(seed);
    for _ in 0..SAMPLES {
        let (uc, u) = (rng.f32(), rng.vec2());
        match b.sample(wo, uc, u) {
            Some(s) if s.pdf > 0.0 && !s.specular => {
                assert!(s.wi.is_finite() && (s.wi.length() - 1.0).abs() < 1e-3, "{name}: bad wi {:?}", s.wi);
                obs[bin_of(s.wi)] += 1.0;
            }
            _ => obs[THETA_BINS * PHI_BINS] += 1.0,
        }
    }
    let mut exp = vec![0.0f64; THETA_BINS * PHI_BINS + 1];
    let (dt, dp) = (PI / THETA_BINS as f64, 2.0 * PI / PHI_BINS as f64);
    let mut total = 0.0;
    for t in 0..THETA_BINS {
        for p in 0..PHI_BINS {
            let mut s = 0.0;
            for i in 0..SUB {
                let theta = (t as f64 + (i as f64 + 0.5) / SUB as f64) * dt;
                let mut row = 0.0;
                for j in 0..SUB {
                    let phi = (p as f64 + (j as f64 + 0.5) / SUB as f64) * dp;
                    row += b.pdf(wo, dir(theta, phi)) as f64;
                }
                s += row * theta.sin();
            }
            let integral = s * dt * dp / (SUB * SUB) as f64;
            total += integral;
            exp[t * PHI_BINS + p] = integral * SAMPLES as f64;
        }
    }
    assert!(total < 1.0 + 2e-3, "{name}: pdf integrates to {total} > 1");
    exp[THETA_BINS * PHI_BINS] = (1.0 - total).max(0.0) * SAMPLES as f64;
    let (chsq, dof) = chi2_statistic(&obs, &exp).unwrap_or_else(|e| panic!("{name}: {e}"));
    let limit = chi2_quantile(dof as f64, Z_1E3);
    eprintln!("{name}: chi2 = {chsq:.1}, dof = {dof}, limit = {limit:.1}, ∫pdf = {total:.4}");
    assert!(chsq < limit, "{name}: chi2 {chsq:.1} ≥ {limit:.1} (dof {dof}), ∫pdf = {total:.4}");
}

const ALPHAS: [(f32, f32); 3] = [(0.1, 0.1), (0.5, 0.5), (0.05, 0.4)];

fn wo_set() -> [Vec3; 3] {
    [dir(0.5, 0.3), dir(1.2, 2.0), dir(PI - 0.7, 4.0)]
}

#[test]
fn chi2_rough_conductor() {
    for (k, &(ax, ay)) in ALPHAS.iter().enumerate() {
        let b = B::Conductor(RoughConductor::new(Rgb::new(0.2, 0.9, 1.1), Rgb::new(3.9, 2.4, 2.1), ax, ay));
        for (j, wo) in wo_set().into_iter().enumerate() {
            chi2_test(&format!("conductor α=({ax},{ay}) wo={wo}"), b, wo, 100 + (k * 10 + j) as u64);
        }
    }
}

#[test]
fn chi2_rough_dielectric() {
    for eta in [1.5f32, 1.0 / 1.5] {
        for (k, &(ax, ay)) in ALPHAS.iter().enumerate() {
            let b = B::Dielectric(Dielectric::new(eta, ax, ay));
            for (j, wo) in wo_set().into_iter().enumerate() {
                let name = format!("dielectric η={eta} α=({ax},{ay}) wo={wo}");
                chi2_test(&name, b, wo, 200 + (k * 10 + j) as u64 + (eta * 1000.0) as u64);
            }
        }
    }
}

#[test]
fn chi2_diffuse_transmission() {
    let b = B::DiffTrans(DiffuseTransmission::new(Rgb::new(0.2, 0.3, 0.25), Rgb::new(0.6, 0.5, 0.4)));
    for (j, wo) in wo_set().into_iter().enumerate() {
        chi2_test(&format!("diffuse transmission wo={wo}"), b, wo, 300 + j as u64);
    }
}

/// `(mean, standard error)` of the sample weights (0 for failed samples),
/// with transmitted weights multiplied by `eta²` when `undo_eta` (energy
/// rather than radiance).
fn albedo(b: B, wo: Vec3, n: usize, seed: u64, undo_eta: bool) -> (f64, f64) {
    let mut rng = Rng(seed);
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let (uc, u) = (rng.f32(), rng.vec2());
        let w = match b.sample(wo, uc, u) {
            Some(bs) => {
                let e = if undo_eta && bs.transmission { bs.eta * bs.eta } else { 1.0 };
                (bs.weight.g * e) as f64
            }
            None => 0.0,
        };
        s += w;
        s2 += w * w;
    }
    let m = s / n as f64;
    (m, ((s2 / n as f64 - m * m).max(0.0) / n as f64).sqrt())
}

/// `∫ f(wo, wi) |cos θi| dω` by midpoint quadrature over the sphere in
/// (θ, φ), from `eval` only (independent of `sample`); transmitted values are
/// multiplied by `eta²` of the side crossed when `eta` is given.
fn quad_albedo(b: B, wo: Vec3, eta: Option<f32>) -> f64 {
    let (nt, np) = (2048usize, 512usize);
    let mut s = 0.0;
    for i in 0..nt {
        let theta = (i as f64 + 0.5) / nt as f64 * PI;
        let mut row = 0.0;
        for j in 0..np {
            let wi = dir(theta, (j as f64 + 0.5) / np as f64 * 2.0 * PI);
            let mut f = (b.eval(wo, wi).g * wi.z.abs()) as f64;
            if let Some(eta) = eta {
                if wi.z * wo.z < 0.0 {
                    let etap = if wo.z > 0.0 { eta } else { 1.0 / eta };
                    f *= (etap * etap) as f64;
                }
            }
            row += f;
        }
        s += row * theta.sin();
    }
    s * (PI / nt as f64) * (2.0 * PI / np as f64)
}

#[test]
fn white_furnace_conductor() {
    // |η + ik| huge ⇒ F = 1 to f32 precision.
    let (eta, k) = (Rgb::ONE, Rgb::splat(1e4));
    assert!(fr_complex(0.3, 1.0, 1e4) > 0.9999);
    for wo in [dir(0.0, 0.0), dir(0.5, 0.3), dir(1.0, 1.0)] {
        let mut prev = 1.0 + 1e-6;
        for alpha in [0.01f32, 0.1, 0.2, 0.3, 0.5, 0.8, 1.0] {
            let b = B::Conductor(RoughConductor::new(eta, k, alpha, alpha));
            let (e, se) = albedo(b, wo, 200_000, 7, false);
            eprintln!("conductor furnace θo={:.2} α={alpha}: {e:.4} ± {se:.4}", wo.z.acos());
            assert!(e <= 1.0 + 1e-4, "energy {e} > 1");
            // GGX's long tail: even at normal incidence a fraction α²/(1+α²)
            // of the visible normals reflects below the horizon.
            if wo.z == 1.0 {
                assert!(e <= 1.0 / (1.0 + (alpha * alpha) as f64) + 4.0 * se, "α={alpha}: {e}");
            }
            if alpha <= 0.2 {
                assert!(e > 0.9, "α={alpha}: energy {e} ≤ 0.9");
            }
            if alpha >= 0.1 {
                let q = quad_albedo(b, wo, None);
                assert!((q - e).abs() < 5.0 * se + 2e-3, "α={alpha}: quadrature {q} vs sampling {e} ± {se}");
            }
            // Same random numbers for every alpha: the loss grows with roughness.
            assert!(e < prev, "α={alpha}: {e} not below {prev}");
            prev = e;
        }
    }
    // The smooth limit is a lossless mirror.
    let s = RoughConductor::new(eta, k, 0.0, 0.0).sample(dir(0.5, 0.3), 0.5, Vec2::splat(0.5)).unwrap();
    assert!(s.specular && (s.weight.g - 1.0).abs() < 1e-4);
}

#[test]
fn white_furnace_dielectric() {
    for eta in [1.5f32, 1.0 / 1.5] {
        for wo in [dir(0.5, 0.3), dir(PI - 0.6, 1.0), dir(1.2, 2.0)] {
            let mut prev = 1.0 + 1e-6;
            for alpha in [0.05f32, 0.1, 0.3, 0.5] {
                let b = B::Dielectric(Dielectric::new(eta, alpha, alpha));
                let (e, se) = albedo(b, wo, 200_000, 11, true);
                eprintln!("dielectric furnace η={eta} θo={:.2} α={alpha}: {e:.4} ± {se:.4}", wo.z.acos());
                assert!(e <= 1.0 + 4.0 * se + 1e-4, "energy {e} ± {se} > 1");
                if alpha <= 0.1 {
                    assert!(e > 0.93, "α={alpha}: energy {e} not close to 1");
                }
                if alpha >= 0.1 {
                    let q = quad_albedo(b, wo, Some(eta));
                    assert!((q - e).abs() < 5.0 * se + 3e-3, "α={alpha}: quadrature {q} vs sampling {e} ± {se}");
                }
                assert!(e < prev + 3.0 * se, "α={alpha}: {e} not below {prev}");
                prev = e;
            }
        }
    }
}

#[test]
fn smooth_dielectric_conserves_energy_exactly() {
    for eta in [1.5f32, 1.0 / 1.5, 1.33] {
        let g = Dielectric::new(eta, 0.0, 0.0);
        for i in 0..200 {
            let theta = (i as f64 + 0.5) / 200.0 * PI;
            let wo = dir(theta, 0.7 * i as f64);
            if wo.z == 0.0 {
                continue;
            }
            let r = fr_dielectric(wo.z, eta);
            // Expected weight, summed over both Dirac lobes: Σ P(lobe) weight η².
            let mut e = 0.0;
            for uc in [0.0f32, 0.999_999] {
                if let Some(s) = g.sample(wo, uc, Vec2::splat(0.5)) {
                    let scale = if s.transmission { s.eta * s.eta } else { 1.0 };
                    let p = if uc == 0.0 { r } else { 1.0 - r };
                    if (uc == 0.0) != s.transmission {
                        e += p * s.weight.g * scale;
                    }
                    if s.transmission {
                        assert!(s.wi.z * wo.z < 0.0 && (s.pdf - (1.0 - r)).abs() < 1e-6);
                    }
                }
            }
            if r >= 1.0 {
                // TIR: the reflection lobe carries everything.
                assert!((e - 1.0).abs() < 1e-6, "TIR energy {e}");
            }
            assert!((e - 1.0).abs() < 1e-5, "η={eta} θ={theta}: R + T = {e}");
        }
    }
    // The thin slab is lossless too.
    let t = ThinDielectric::new(1.5);
    for c in [0.05f32, 0.5, 1.0] {
        let (r, tr) = t.reflectance(c);
        assert!((r + tr - 1.0).abs() < 1e-6 && r > fr_dielectric(c, 1.5) - 1e-7);
    }
}

fn rel_eq(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()) + 1e-7
}

#[test]
fn reciprocity() {
    let mut rng = Rng(42);
    let random_dir = |rng: &mut Rng| {
        let z = 1.0 - 2.0 * rng.f32();
        let phi = 2.0 * std::f32::consts::PI * rng.f32();
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    };
    let conductor = RoughConductor::new(Rgb::new(0.2, 0.9, 1.1), Rgb::new(3.9, 2.4, 2.1), 0.3, 0.1);
    let (mut n_refl, mut n_trans, mut n_loose) = (0, 0, 0u32);
    for eta in [1.5f32, 1.0 / 1.5] {
        let glass = Dielectric::new(eta, 0.4, 0.2);
        for _ in 0..20_000 {
            let (wo, wi) = (random_dir(&mut rng), random_dir(&mut rng));
            let (a, b) = (conductor.eval(wo, wi), conductor.eval(wi, wo));
            assert!(rel_eq(a.r, b.r, 1e-4) && rel_eq(a.b, b.b, 1e-4), "conductor {wo} {wi}: {a:?} vs {b:?}");
            let (a, b) = (glass.eval(wo, wi).g, glass.eval(wi, wo).g);
            if wo.z * wi.z > 0.0 {
                n_refl += (a > 0.0) as u32;
                assert!(rel_eq(a, b, 1e-3), "dielectric reflection {wo} {wi}: {a} vs {b}");
            } else {
                n_trans += (a > 0.0) as u32;
                // Index on each side: outside 1, inside η.
                let n_of = |w: Vec3| if w.z > 0.0 { 1.0 } else { eta };
                let (no, ni) = (n_of(wo), n_of(wi));
                // Radiance BTDF: f(wo, wi) / η_o² = f(wi, wo) / η_i². Near the
                // critical angle 1 − F cancels in f32: allow a few looser cases.
                let (x, y) = (a / (no * no), b / (ni * ni));
                // Also where wi or wo grazes the microfacet (|w·wm| → 0).
                let wm = (wo + wi * (ni / no)).normalize();
                if wm.dot(wi).abs() > 1e-2 && wm.dot(wo).abs() > 1e-2 {
                    assert!(rel_eq(x, y, 2e-2), "dielectric transmission {wo} {wi}: {a} vs {b}");
                }
                n_loose += !rel_eq(x, y, 1e-3) as u32;
            }
        }
    }
    assert!(n_refl > 1000 && n_trans > 1000, "{n_refl} {n_trans}");
    assert!(n_loose * 200 < n_trans, "{n_loose} of {n_trans} transmission pairs off by > 1e-3");
    let dt = DiffuseTransmission::new(Rgb::splat(0.3), Rgb::splat(0.6));
    for _ in 0..1000 {
        let (wo, wi) = (random_dir(&mut rng), random_dir(&mut rng));
        assert_eq!(dt.eval(wo, wi), dt.eval(wi, wo));
    }
}

#[test]
fn fresnel_values() {
    assert!((fr_dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
    // Brewster's angle: p-polarised reflectance vanishes, the unpolarised
    // value is half the s-polarised one.
    let cb = 1.5f32.atan().cos();
    let (rp, rs) = fr_dielectric_polarized(cb, 1.5);
    assert!(rp < 1e-6 && (fr_dielectric(cb, 1.5) - rs / 2.0).abs() < 1e-6);
    // Total internal reflection beyond the critical angle for η < 1.
    let crit = (1.0f64 / 1.5).asin();
    for d in [0.001, 0.1, 0.5] {
        assert_eq!(fr_dielectric((crit + d).cos() as f32, 1.0 / 1.5), 1.0);
        assert!(fr_dielectric((crit - d).cos() as f32, 1.0 / 1.5) < 1.0);
    }
    // Conductors at normal incidence: ((n−1)² + k²) / ((n+1)² + k²).
    let gold = (Rgb::new(0.143, 0.374, 1.442), Rgb::new(3.983, 2.385, 1.603));
    let copper = (Rgb::new(0.2004, 0.924, 1.1022), Rgb::new(3.9129, 2.4528, 2.1421));
    for (eta, k) in [gold, copper] {
        let f = fr_complex_rgb(1.0, eta, k);
        for (f, (n, k)) in f.to_array().into_iter().zip(eta.to_array().into_iter().zip(k.to_array())) {
            let want = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
            assert!((f - want).abs() < 1e-5, "{f} vs {want}");
        }
        // Reflectance rises to 1 at grazing incidence.
        assert!(fr_complex_rgb(1e-4, eta, k).max_component() > 0.99);
    }
}

// ---- coateddiffuse (pbrt-v4 LayeredBxDF) ------------------------------------
//
// pbrt's layered `pdf` is an approximation (a stochastic estimate of the
// single-internal-bounce density mixed with a uniform sphere), not the
// density `sample` draws from, so a chi-square test of sample counts against
// it would rightly fail. What must hold exactly is that `sample`'s weights
// are unbiased for `f cos / p`: binned by direction, their mean equals
// `∫_bin eval cos dω`. That is tested below with a chi-square statistic whose
// per-bin variances are estimated from both sides.

fn coated(alpha: f32, albedo: f32, max_depth: u32, n_samples: u32) -> Layered {
    Layered {
        coat: Dielectric::new(1.5, alpha, alpha),
        base: LayerBase::Diffuse(Rgb::new(0.3, 0.6, 0.9)),
        thickness: 0.1,
        albedo: Rgb::splat(albedo),
        g: 0.3,
        max_depth,
        n_samples,
    }
}

const HT: usize = 6;
const HP: usize = 6;

fn hemi_bin(w: Vec3) -> Option<usize> {
    if w.z <= 0.0 {
        return None;
    }
    let theta = (w.z as f64).clamp(-1.0, 1.0).acos();
    let mut phi = (w.y as f64).atan2(w.x as f64);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let t = ((theta / (PI / 2.0) * HT as f64) as usize).min(HT - 1);
    let p = ((phi / (2.0 * PI) * HP as f64) as usize).min(HP - 1);
    Some(t * HP + p)
}

/// Weighted histogram of `sample` (non-Dirac samples) against quadrature of
/// `eval cos`; returns (statistic, dof, Σ sampled, Σ quadrature).
fn coated_weight_test(name: &str, b: Layered, wo: Vec3, seed: u64) {
    let n = 200_000usize;
    let (mut s, mut s2) = (vec![0.0f64; HT * HP], vec![0.0f64; HT * HP]);
    let (mut spec, mut spec2) = (0.0f64, 0.0f64);
    let mut rng = Rng(seed);
    for _ in 0..n {
        let (uc, u) = (rng.f32(), rng.vec2());
        let Some(bs) = b.sample(wo, uc, u) else { continue };
        assert!(bs.weight.is_finite() && bs.pdf > 0.0 && !bs.transmission, "{name}: {bs:?}");
        let w = bs.weight.g as f64;
        if bs.specular {
            spec += w;
            spec2 += w * w;
        } else if let Some(k) = hemi_bin(bs.wi) {
            s[k] += w;
            s2[k] += w * w;
        }
    }
    // `eval` is a heavy-tailed estimate near Dirac-like paths (a smooth base
    // under a rough coat): average more walks per direction (`sample` does
    // not use `n_samples`).
    let be = Layered { n_samples: 16, ..b };
    let (sub_t, sub_p) = (12usize, 12usize);
    let (dt, dp) = (PI / 2.0 / HT as f64, 2.0 * PI / HP as f64);
    let (mut chsq, mut tot_s, mut tot_q) = (0.0, 0.0, 0.0);
    for t in 0..HT {
        for p in 0..HP {
            let k = t * HP + p;
            let mut vals = Vec::with_capacity(sub_t * sub_p);
            for i in 0..sub_t {
                let theta = (t as f64 + (i as f64 + 0.5) / sub_t as f64) * dt;
                for j in 0..sub_p {
                    let phi = (p as f64 + (j as f64 + 0.5) / sub_p as f64) * dp;
                    let wi = dir(theta, phi);
                    vals.push(be.eval(wo, wi).g as f64 * wi.z as f64 * theta.sin() * dt * dp);
                }
            }
            let m = vals.len() as f64;
            let q_mean = vals.iter().sum::<f64>() / m;
            let q_var = vals.iter().map(|v| (v - q_mean).powi(2)).sum::<f64>() / (m - 1.0) / m;
            // Each value already carries the whole bin's dθ dφ: the mean is the integral.
            let q = q_mean;
            let mean = s[k] / n as f64;
            let var = (s2[k] / n as f64 - mean * mean).max(0.0) / n as f64;
            chsq += (mean - q).powi(2) / (var + q_var).max(1e-12);
            tot_s += mean;
            tot_q += q;
        }
    }
    let dof = (HT * HP) as f64;
    let limit = chi2_quantile(dof, Z_1E3);
    eprintln!("{name}: weighted chi2 = {chsq:.1} (limit {limit:.1}); Σ sample = {tot_s:.4}, Σ eval = {tot_q:.4}");
    assert!(chsq < limit, "{name}: weighted chi2 {chsq:.1} ≥ {limit:.1}; Σ sample {tot_s:.4} vs Σ eval {tot_q:.4}");
    if b.coat.distrib.effectively_smooth() {
        // The Dirac coat reflection: chosen with probability R, weight 1.
        let mean = spec / n as f64;
        let se = ((spec2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
        let r = fr_dielectric(wo.z, 1.5) as f64;
        assert!((mean - r).abs() < 5.0 * se + 1e-6, "{name}: specular {mean} ± {se} vs R = {r}");
    } else {
        assert_eq!(spec, 0.0, "{name}: a rough coat has no Dirac lobe");
    }
}

#[test]
fn coated_conductor_sample_weights_match_eval() {
    let gold =
        |alpha: f32| RoughConductor::new(Rgb::new(0.143, 0.374, 1.442), Rgb::new(3.983, 2.385, 1.603), alpha, alpha);
    for (k, (coat, metal)) in [(0.0f32, 0.2f32), (0.3, 0.0), (0.2, 0.4)].into_iter().enumerate() {
        for (i, theta) in [0.3f64, 1.1].into_iter().enumerate() {
            let b = Layered { base: LayerBase::Conductor(gold(metal)), ..coated(coat, 0.0, 10, 1) };
            let name = format!("coated conductor coat α={coat} metal α={metal} θo={theta}");
            coated_weight_test(&name, b, dir(theta, 0.4), (500 + k * 10 + i) as u64);
        }
    }
}

#[test]
fn coated_diffuse_sample_weights_match_eval() {
    for (k, alpha) in [0.0f32, 0.3].into_iter().enumerate() {
        for (j, albedo) in [0.0f32, 0.7].into_iter().enumerate() {
            for (i, theta) in [0.3f64, 1.1].into_iter().enumerate() {
                let b = coated(alpha, albedo, 10, 1);
                let wo = dir(theta, 0.4);
                coated_weight_test(
                    &format!("coated α={alpha} albedo={albedo} θo={theta}"),
                    b,
                    wo,
                    (k * 100 + j * 10 + i) as u64,
                );
            }
        }
    }
}

/// `(mean, standard error)` of the coated BSDF's sample weights (all lobes).
fn coated_albedo(b: Layered, wo: Vec3, n: usize, seed: u64) -> (f64, f64) {
    let mut rng = Rng(seed);
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let (uc, u) = (rng.f32(), rng.vec2());
        let w = b.sample(wo, uc, u).map_or(0.0, |bs| bs.weight.g as f64);
        s += w;
        s2 += w * w;
    }
    let m = s / n as f64;
    (m, ((s2 / n as f64 - m * m).max(0.0) / n as f64).sqrt())
}

#[test]
fn coated_diffuse_white_furnace() {
    // A (nearly) zero thickness: with albedo 0 the layer is a pure absorber
    // of optical thickness `thickness` (pbrt's `Tr`).
    let white = |alpha: f32, max_depth: u32| Layered {
        base: LayerBase::Diffuse(Rgb::ONE),
        albedo: Rgb::ZERO,
        thickness: 1e-5,
        ..coated(alpha, 0.0, max_depth, 1)
    };
    for alpha in [0.0f32, 0.3] {
        for theta in [0.0f64, 0.6, 1.2] {
            let wo = dir(theta, 0.2);
            let (e, se) = coated_albedo(white(alpha, 100), wo, 100_000, 5);
            let (e10, se10) = coated_albedo(white(alpha, 10), wo, 100_000, 5);
            eprintln!("coated furnace α={alpha} θ={theta}: {e:.4} ± {se:.4} (maxdepth 10: {e10:.4} ± {se10:.4})");
            assert!(e <= 1.0 + 4.0 * se, "α={alpha} θ={theta}: energy {e} ± {se} > 1");
            // Truncating the walk loses energy, never adds it.
            assert!(e10 <= e + 4.0 * (se * se + se10 * se10).sqrt(), "{e10} vs {e}");
            if theta == 0.0 {
                // A lossless base under a lossless smooth coat reflects everything.
                // The rough coat's single-scattering microfacet model loses the
                // light its facets send below the horizon, at every one of the
                // walk's internal reflections (mostly grazing, beyond the critical
                // angle): about 30 % at α = 0.3.
                let floor = if alpha == 0.0 { 0.98 } else { 0.6 };
                assert!(e > floor, "α={alpha}: normal-incidence albedo {e} ≤ {floor}");
                assert!(e10 > 0.9 * e, "α={alpha}: maxdepth 10 albedo {e10} vs {e}");
            }
        }
    }
    // A perfect mirror under the coat (|η + ik| huge: F = 1) is lossless too.
    for (alpha, floor) in [(0.0f32, 0.999), (0.2, 0.85)] {
        let mirror = RoughConductor::new(Rgb::ONE, Rgb::splat(1e4), alpha, alpha);
        let b = Layered { base: LayerBase::Conductor(mirror), ..white(0.0, 100) };
        let (e, se) = coated_albedo(b, Vec3::Z, 50_000, 9);
        eprintln!("coated mirror α={alpha} furnace: {e:.4} ± {se:.4}");
        assert!(e <= 1.0 + 4.0 * se + 1e-4 && e > floor, "coated mirror α={alpha} albedo {e} ± {se}");
    }
    // An absorbing base reflects less: the test can fail.
    let grey = Layered { base: LayerBase::Diffuse(Rgb::splat(0.5)), ..white(0.0, 100) };
    let (e, _) = coated_albedo(grey, Vec3::Z, 50_000, 5);
    assert!(e < 0.7, "grey base albedo {e}");
}

/// Independent estimates of the stochastic `eval` at `(wo, wi)`: the same
/// pair perturbed by ~1e-4 (far below the BSDF's scale of variation) seeds
/// independent walks.
fn eval_estimates(b: &Layered, wo: Vec3, wi: Vec3, k: usize) -> (f64, f64) {
    let mut v = Vec::with_capacity(k);
    for i in 0..k {
        let e = 1e-4 * (i as f32 + 1.0);
        let wo = (wo + Vec3::new(e, -e, 0.0)).normalize();
        v.push(b.eval(wo, wi).g as f64);
    }
    let m = v.iter().sum::<f64>() / k as f64;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k as f64 - 1.0) / k as f64;
    (m, var)
}

#[test]
fn coated_diffuse_reciprocity() {
    let mut rng = Rng(77);
    for (alpha, albedo) in [(0.0f32, 0.0f32), (0.3, 0.0), (0.3, 0.7)] {
        let b = coated(alpha, albedo, 10, 8);
        let (mut zsum, mut big, pairs) = (0.0f64, 0, 60);
        for _ in 0..pairs {
            let up = |rng: &mut Rng| {
                let z = 0.1 + 0.9 * rng.f32();
                let phi = 2.0 * std::f32::consts::PI * rng.f32();
                let r = (1.0 - z * z).sqrt();
                Vec3::new(r * phi.cos(), r * phi.sin(), z)
            };
            let (wo, wi) = (up(&mut rng), up(&mut rng));
            let (a, va) = eval_estimates(&b, wo, wi, 16);
            let (c, vc) = eval_estimates(&b, wi, wo, 16);
            let z = (a - c) / (va + vc).max(1e-16).sqrt();
            zsum += z;
            big += (z.abs() > 4.0) as u32;
            assert!(z.abs() < 6.0, "α={alpha} albedo={albedo}: f(wo,wi) {a} vs f(wi,wo) {c} (z = {z:.1})");
        }
        let zmean = zsum / pairs as f64;
        eprintln!("coated reciprocity α={alpha} albedo={albedo}: mean z {zmean:.2}, |z|>4: {big}");
        assert!(big <= 2 && zmean.abs() < 5.0 / (pairs as f64).sqrt(), "mean z {zmean}, {big} outliers");
    }
}
