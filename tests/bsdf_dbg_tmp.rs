use eclat::material::*;
use eclat::math::*;
use eclat::spectrum::Rgb;
#[test]
fn dbg() {
    let c = RoughConductor::new(Rgb::ONE, Rgb::splat(1e4), 0.3, 0.3);
    let wo = Vec3::Z;
    let n = 200;
    let (mut none, mut sw, mut sf) = (0, 0.0f64, 0.0f64);
    for i in 0..n { for j in 0..n {
        let u = Vec2::new((i as f32 + 0.5)/n as f32, (j as f32+0.5)/n as f32);
        match c.sample(wo, 0.5, u) { None => none += 1, Some(s) => { sw += s.weight.g as f64; sf += (c.eval(wo, s.wi).g * s.wi.z / c.pdf(wo, s.wi)) as f64; } }
    }}
    eprintln!("X none {none} mean w {} via eval {}", sw / (n*n) as f64, sf / (n*n) as f64);
    let d = TrowbridgeReitz::new(0.3, 0.3);
    for t in [0.1f32, 0.5, 1.0, 1.4] { let w = Vec3::new(t.sin(), 0.0, t.cos()); eprintln!("X lambda {t} {} {}", d.lambda(w), d.g1(w)); }
}
