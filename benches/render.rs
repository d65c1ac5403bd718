//! End-to-end path-tracing throughput on the built-in Cornell box
//! (`--rr-depth 1`): the x86-64-v3 loop with its eight-path lane kernel, the
//! same loop one path at a time, and the portable loop.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use eclat::integrator::World;
use eclat::render::{render_world_isa, Isa, NoProgress, RenderOptions};
use std::time::Duration;

fn bench_render(c: &mut Criterion) {
    let mut scene = eclat::scene::builtin("cornell-box").expect("built-in").expect("loads");
    scene.film.xresolution = 128;
    scene.film.yresolution = 128;
    scene.sampler.spp = 8;
    scene.integrator.max_depth = 7;
    // pbrt-v4's roulette, the workload this guard has timed since before the
    // default changed to 3 (more rays per sample, fewer samples per second).
    scene.integrator.rr_depth = 1;
    let world = World::new(&scene);
    let opts = RenderOptions::full(&scene);
    let mut g = c.benchmark_group("render");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.throughput(Throughput::Elements(128 * 128 * 8));
    // The run-time dispatched loop (x86-64-v3 where the processor has it)
    // and the portable one, so a regression in either shows.
    let mut isas = vec![Isa::detect()];
    if isas[0] != Isa::Baseline {
        isas.push(Isa::Baseline);
    }
    for isa in isas {
        g.bench_function(format!("cornell_128px_8spp_maxdepth7 {} (samples)", isa.name()), |b| {
            b.iter(|| render_world_isa(&world, &opts, &NoProgress, isa))
        });
    }
    // The x86-64-v3 loop one path at a time (`--no-lanes`): the eight-path
    // lane kernel above runs on this scene by default.
    if Isa::detect() == Isa::X86_64V3 && world.supports_lanes() {
        let one = RenderOptions { lanes: false, ..opts.clone() };
        g.bench_function("cornell_128px_8spp_maxdepth7 x86-64-v3 one path at a time (samples)", |b| {
            b.iter(|| render_world_isa(&world, &one, &NoProgress, Isa::X86_64V3))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_render);
criterion_main!(benches);
