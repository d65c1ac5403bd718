//! Analytic shapes: intersection against closed forms (proptest), partial
//! shapes, transforms, and sphere/disk area lights against closed-form
//! irradiance and against BSDF-style sampling (MIS consistency).

use eclat::geometry::{Quadric, QuadricKind, Ray};
use eclat::integrator::World;
use eclat::light::LightSet;
use eclat::math::sampling::cosine_hemisphere;
use eclat::math::{Frame, Vec2, Vec3};
use eclat::scene::{load_str, Scene};
use glam::{DMat4, DQuat, DVec3};
use proptest::prelude::*;
use std::f64::consts::PI;

/// Closed-form object-space roots of `|o + t d|² = r²` (plain formula, f64).
fn sphere_roots(o: DVec3, d: DVec3, r: f64) -> Option<(f64, f64)> {
    let a = d.dot(d);
    let b = 2.0 * o.dot(d);
    let c = o.dot(o) - r * r;
    let disc = b * b - 4.0 * a * c;
    (disc >= 0.0).then(|| ((-b - disc.sqrt()) / (2.0 * a), (-b + disc.sqrt()) / (2.0 * a)))
}

fn transform(scale: [f64; 3], axis: [f64; 3], angle: f64, t: [f64; 3]) -> DMat4 {
    let axis = DVec3::from(axis).try_normalize().unwrap_or(DVec3::Z);
    DMat4::from_scale_rotation_translation(DVec3::from(scale), DQuat::from_axis_angle(axis, angle), DVec3::from(t))
}

fn v3() -> impl Strategy<Value = [f64; 3]> {
    [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Under random non-uniform scale, rotation and translation: a hit lies
    /// on the surface, its t is the first positive closed-form root, and a
    /// ray whose closed-form discriminant is negative misses.
    #[test]
    fn sphere_hits_match_the_quadratic(
        scale in [0.3f64..3.0, 0.3f64..3.0, 0.3f64..3.0], axis in v3(), angle in 0.0f64..6.3,
        tr in v3(), o in [-6.0f64..6.0, -6.0f64..6.0, -6.0f64..6.0], aim in v3(), r in 0.2f64..2.0,
    ) {
        let m = transform(scale, axis, angle, tr);
        let q = Quadric::new(QuadricKind::sphere(r, -r, r, 360.0), m, false).unwrap();
        let o = DVec3::from(o);
        let target = m.transform_point3(DVec3::from(aim) * r);
        let ray = Ray::new(o.as_vec3(), (target - o).as_vec3());
        let inv = m.inverse();
        let (oo, od) = (inv.transform_point3(ray.o.as_dvec3()), inv.transform_vector3(ray.d.as_dvec3()));
        let expect = sphere_roots(oo, od, r).and_then(|(t0, t1)| [t0, t1].into_iter().find(|&t| t > 1e-6));
        match (q.intersect(&ray, f32::INFINITY), expect) {
            (Some(h), Some(t)) => {
                prop_assert!((h.t as f64 - t).abs() <= 1e-4 * t.max(1.0), "t {} vs {}", h.t, t);
                let p_obj = inv.transform_point3(h.p.as_dvec3());
                prop_assert!((p_obj.length() - r).abs() <= 1e-4 * r, "off the surface: {}", p_obj.length());
                // Outward front normal, unit length, perpendicular to the surface.
                let n_expect = (q.normal_matrix * p_obj).normalize();
                prop_assert!((h.n.as_dvec3() - n_expect).length() < 1e-3);
                prop_assert!((0.0..=1.0).contains(&h.uv.x) && (0.0..=1.0).contains(&h.uv.y));
            }
            (None, None) => {}
            (Some(h), None) => prop_assert!(false, "spurious hit at t = {}", h.t),
            (None, Some(t)) => {
                // Only grazing rays may disagree.
                let (t0, t1) = sphere_roots(oo, od, r).unwrap();
                prop_assert!((t1 - t0).abs() < 1e-3 * t.max(1.0), "missed a hit at t = {t}");
            }
        }
    }

    /// Partial spheres: a hit satisfies the z and phi clips and is the first
    /// root that does.
    #[test]
    fn partial_sphere_clips(
        o in [-4.0f64..4.0, -4.0f64..4.0, -4.0f64..4.0], aim in v3(),
        zmin in -1.0f64..0.5, dz in 0.1f64..1.5, phimax in 30.0f64..360.0,
    ) {
        let kind = QuadricKind::sphere(1.0, zmin, zmin + dz, phimax);
        let q = Quadric::new(kind, DMat4::IDENTITY, false).unwrap();
        let o = DVec3::from(o);
        let ray = Ray::new(o.as_vec3(), (DVec3::from(aim) - o).as_vec3());
        let d = ray.d.as_dvec3();
        let inside = |t: f64| {
            let p = o + d * t;
            let phi = p.y.atan2(p.x).rem_euclid(2.0 * PI);
            p.z >= zmin.max(-1.0) - 1e-9 && p.z <= (zmin + dz).min(1.0) + 1e-9 && phi <= phimax.to_radians() + 1e-9
        };
        let expect = sphere_roots(o, d, 1.0).and_then(|(t0, t1)| [t0, t1].into_iter().find(|&t| t > 1e-6 && inside(t)));
        let got = q.intersect(&ray, f32::INFINITY);
        match (got, expect) {
            (Some(h), Some(t)) => prop_assert!((h.t as f64 - t).abs() < 1e-4 * t.max(1.0)),
            (None, None) => {}
            (g, e) => {
                // Disagreement only at a clip boundary.
                let t = e.unwrap_or_else(|| g.unwrap().t as f64);
                let p = o + d * t;
                let phi = p.y.atan2(p.x).rem_euclid(2.0 * PI);
                let near = (p.z - zmin.max(-1.0)).abs() < 1e-4 || (p.z - (zmin + dz).min(1.0)).abs() < 1e-4
                    || (phi - phimax.to_radians()).abs() < 1e-4 || phi < 1e-4;
                prop_assert!(near, "got {g:?}, expected {e:?}");
            }
        }
    }

    /// Disks: hit iff the plane point lies in the annulus and the phi range.
    #[test]
    fn annulus_hits(
        o in [-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0], aim in [-2.0f64..2.0, -2.0f64..2.0],
        ri in 0.0f64..0.9, phimax in 30.0f64..360.0, h in -0.5f64..0.5,
    ) {
        let q = Quadric::new(QuadricKind::disk(h, 1.0, ri, phimax), DMat4::IDENTITY, false).unwrap();
        let o = DVec3::from(o);
        let target = DVec3::new(aim[0], aim[1], h);
        let ray = Ray::new(o.as_vec3(), (target - o).as_vec3());
        let d = ray.d.as_dvec3();
        let t = (h - o.z) / d.z;
        let p = o + d * t;
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let phi = p.y.atan2(p.x).rem_euclid(2.0 * PI);
        let expect = t > 0.0 && rho <= 1.0 && rho >= ri && phi <= phimax.to_radians();
        let boundary = (rho - 1.0).abs() < 1e-4 || (rho - ri).abs() < 1e-4
            || (phi - phimax.to_radians()).abs() < 1e-4 || phi < 1e-4 || d.z.abs() < 1e-6;
        let got = q.intersect(&ray, f32::INFINITY);
        prop_assert!(got.is_some() == expect || boundary, "got {got:?}, expected hit = {expect}");
        if let Some(hit) = got {
            prop_assert!((hit.p.z as f64 - h).abs() < 1e-5);
            prop_assert!((hit.t as f64 - t).abs() < 1e-4 * t.max(1.0));
            prop_assert!(hit.n.z > 0.999, "disks face +z");
            let v = (1.0 - rho) / (1.0 - ri);
            prop_assert!((hit.uv.y as f64 - v).abs() < 1e-3, "v = {} vs {v}", hit.uv.y);
        }
    }
}

#[test]
fn spawned_rays_do_not_reenter() {
    // Rays leaving a hit (offset as the integrators do) never hit the same
    // convex surface again on the outside, and cross to the far side inside.
    let q = Quadric::new(
        QuadricKind::sphere(1.0, -1.0, 1.0, 360.0),
        transform([3.0, 1.0, 0.5], [1.0, 1.0, 0.0], 0.7, [100.0, -50.0, 3.0]),
        false,
    )
    .unwrap();
    let mut n_bad = 0;
    for i in 0..2000 {
        let u = Vec2::new((i as f32 * 0.618_034).fract(), (i as f32 * 0.754_877_7).fract());
        let dir = eclat::math::sampling::uniform_sphere(u);
        let c = Vec3::new(100.0, -50.0, 3.0);
        let ray = Ray::new(c + 10.0 * dir, -dir);
        let Some(h) = q.intersect(&ray, f32::INFINITY) else { continue };
        let local = cosine_hemisphere(u);
        if local.z <= 0.0 {
            // The disk's rim (here u = 0) maps to a tangent direction of pdf
            // 0, which the BSDF sampling routines reject: never traced.
            continue;
        }
        let out = Frame::from_normal(h.n).to_world(local);
        let o = eclat::geometry::offset_ray_origin(h.p, h.n, out);
        if q.intersect(&Ray::new(o, out), f32::INFINITY).is_some() {
            n_bad += 1;
        }
        let o = eclat::geometry::offset_ray_origin(h.p, h.n, -out);
        if q.intersect(&Ray::new(o, -out), f32::INFINITY).is_some_and(|h2| h2.t < 1e-3) {
            n_bad += 1;
        }
    }
    assert_eq!(n_bad, 0);
}

fn scene(world: &str) -> Scene {
    load_str(&format!("WorldBegin\n{world}\n"), "s.pbrt", std::path::Path::new(".")).expect("scene loads")
}

/// Light-sampling estimate of the irradiance at `p` (normal `n`), with its
/// standard error; every sample's pdf is also checked against `LightSet::pdf`.
fn irradiance(lights: &LightSet, p: Vec3, n: Vec3, samples: u32) -> (f64, f64) {
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for i in 0..samples {
        let u = Vec2::new((i as f32 + 0.5) / samples as f32, (i as f32 * 0.618_034).fract());
        let Some(ls) = lights.sample(p, Vec3::ZERO, 0.5, u) else { continue };
        // The scenes here have a single light, index 0.
        let pdf = lights.pdf(0, p, Vec3::ZERO, ls.p);
        // (Grazing samples, with huge pdfs, amplify the rounding of the point.)
        assert!((pdf - ls.pdf).abs() <= 1e-3 * ls.pdf || ls.pdf > 1e4, "pdf {pdf} vs sample pdf {}", ls.pdf);
        let v = (ls.radiance.average() * ls.wi.dot(n).max(0.0) / ls.pdf) as f64;
        s += v;
        s2 += v * v;
    }
    let n = samples as f64;
    let mean = s / n;
    (mean, ((s2 / n - mean * mean).max(0.0) / n).sqrt())
}

#[test]
fn sphere_light_irradiance_matches_closed_form() {
    // E = π L (r/d)² facing the centre, from outside (cone sampling) for a
    // scaled sphere, and a non-uniformly scaled ellipsoid checked below by MIS.
    for (r, d) in [(1.0f32, 3.0f32), (0.5, 10.0), (2.0, 2.5)] {
        let s = scene(&format!(
            "AttributeBegin\nTranslate 1 2 3\nScale {r} {r} {r}\nAreaLightSource \"diffuse\" \"rgb L\" [2 2 2]\nShape \"sphere\"\nAttributeEnd"
        ));
        let (lights, _) = LightSet::from_scene(&s);
        let p = Vec3::new(1.0, 2.0, 3.0) + Vec3::new(0.0, 0.0, d);
        let (e, se) = irradiance(&lights, p, -Vec3::Z, 20_000);
        let want = PI * 2.0 * (r as f64 / d as f64).powi(2);
        assert!((e - want).abs() <= 4.0 * se + 1e-4 * want, "r {r} d {d}: E {e} ± {se}, want {want}");
        // Power: π L A.
        let want_power = PI * 2.0 * 4.0 * PI * (r as f64).powi(2);
        assert!((lights.total_power() as f64 - want_power).abs() < 1e-3 * want_power);
    }
}

#[test]
fn disk_light_irradiance_matches_closed_form() {
    // Disk of radius r at the origin facing +z; point on the axis at height
    // h facing down: E = π L r² / (h² + r²). Also with a partial annulus
    // (phimax 180: half of it) to exercise the non-concentric path.
    for (r, h) in [(1.0f64, 1.0f64), (0.5, 3.0), (2.0, 0.2)] {
        let s = scene(&format!("AreaLightSource \"diffuse\" \"rgb L\" [3 3 3]\nShape \"disk\" \"float radius\" {r}"));
        let (lights, _) = LightSet::from_scene(&s);
        let (e, se) = irradiance(&lights, Vec3::new(0.0, 0.0, h as f32), -Vec3::Z, 20_000);
        let want = PI * 3.0 * r * r / (h * h + r * r);
        assert!((e - want).abs() <= 4.0 * se + 1e-4 * want, "r {r} h {h}: E {e} ± {se}, want {want}");
        let s = scene(&format!(
            "AreaLightSource \"diffuse\" \"rgb L\" [3 3 3]\nShape \"disk\" \"float radius\" {r} \"float phimax\" 180"
        ));
        let (lights, _) = LightSet::from_scene(&s);
        let (e, se) = irradiance(&lights, Vec3::new(0.0, 0.0, h as f32), -Vec3::Z, 20_000);
        assert!((e - want / 2.0).abs() <= 4.0 * se + 1e-4 * want, "half disk: E {e} ± {se}, want {}", want / 2.0);
    }
    // One-sided: nothing reaches the back.
    let s = scene("AreaLightSource \"diffuse\" \"rgb L\" [3 3 3]\nShape \"disk\"");
    let (lights, _) = LightSet::from_scene(&s);
    assert_eq!(irradiance(&lights, Vec3::new(0.0, 0.0, -1.0), Vec3::Z, 100).0, 0.0);
}

/// Cosine-hemisphere (BSDF-style) estimate of the irradiance: π · mean of
/// the radiance found by tracing, with emission weighted as the integrators do.
fn irradiance_by_tracing(world: &World, p: Vec3, n: Vec3, samples: u32) -> (f64, f64) {
    let frame = Frame::from_normal(n);
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for i in 0..samples {
        let u = Vec2::new((i as f32 + 0.5) / samples as f32, (i as f32 * 0.754_877_7).fract());
        let wi = frame.to_world(cosine_hemisphere(u));
        let v = match world.intersect(&Ray::new(p, wi), f32::INFINITY) {
            Some(h) => (world.emitted(&h, -wi).average() * std::f32::consts::PI) as f64,
            None => 0.0,
        };
        s += v;
        s2 += v * v;
    }
    let n = samples as f64;
    let mean = s / n;
    (mean, ((s2 / n - mean * mean).max(0.0) / n).sqrt())
}

#[test]
fn light_and_bsdf_sampling_agree() {
    // Ellipsoid (area sampling with the exact |det M| |M⁻ᵀn| density), a
    // similarity-transformed sphere (cone sampling), partial sphere, cylinder, rotated annulus, and a point inside a sphere.
    let cases = [
        ("Translate 0 0 3\nRotate 30 1 1 0\nScale 2 0.5 1\nShape \"sphere\"", Vec3::ZERO, Vec3::Z),
        ("Translate 0.5 0 2.5\nRotate 70 0 1 0\nScale 1.5 1.5 1.5\nShape \"sphere\"", Vec3::ZERO, Vec3::Z),
        ("Translate 0 0 2\nShape \"sphere\" \"float zmax\" 0.3 \"float phimax\" 270", Vec3::ZERO, Vec3::Z),
        (
            "Translate 0 0 2\nRotate 90 1 0 0\nShape \"cylinder\" \"float zmin\" -1 \"float zmax\" 2",
            Vec3::ZERO,
            Vec3::Z,
        ),
        ("Translate 0 0 1\nRotate 160 1 0 0\nShape \"disk\" \"float innerradius\" 0.3", Vec3::ZERO, Vec3::Z),
        ("ReverseOrientation\nShape \"sphere\" \"float radius\" 3", Vec3::new(0.5, 0.0, 0.0), Vec3::X),
        // Stochastic alpha ½: hits are accepted half the time, light samples carry ½ L.
        ("Translate 0 0 1\nRotate 180 1 0 0\nShape \"disk\" \"float alpha\" 0.5", Vec3::ZERO, Vec3::Z),
    ];
    for (shape, p, n) in cases {
        let s = scene(&format!("AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [1 1 1]\n{shape}\nAttributeEnd"));
        let world = World::new(&s);
        let (a, sa) = irradiance(&world.lights, p, n, 40_000);
        let (b, sb) = irradiance_by_tracing(&world, p, n, 40_000);
        let tol = 4.0 * (sa * sa + sb * sb).sqrt() + 1e-4;
        assert!(a > 0.0 && (a - b).abs() <= tol, "{shape}: light {a} ± {sa}, bsdf {b} ± {sb}");
    }
}

#[test]
fn rejected_near_hits_let_the_far_side_through() {
    // The alpha hook sees each root in order: rejecting the front of a
    // sphere (or cylinder) returns its back.
    let ray = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
    let s = Quadric::new(QuadricKind::sphere(1.0, -1.0, 1.0, 360.0), DMat4::IDENTITY, false).unwrap();
    assert_eq!(s.intersect(&ray, f32::INFINITY).map(|h| h.t), Some(4.0));
    let back = s.intersect_where(&ray, f32::INFINITY, |h| h.p.z > 0.0).expect("far side");
    assert_eq!((back.t, back.n.z), (6.0, 1.0));
    assert!(s.intersect_where(&ray, f32::INFINITY, |_| false).is_none());
    let c = Quadric::new(QuadricKind::cylinder(1.0, -1.0, 1.0, 360.0), DMat4::IDENTITY, false).unwrap();
    let side = Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::X);
    assert_eq!(c.intersect_where(&side, f32::INFINITY, |h| h.p.x > 0.0).map(|h| h.t), Some(6.0));
}
