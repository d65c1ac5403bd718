#!/usr/bin/env python3
"""Eclat against Mitsuba 3 on the shared Cornell box (driver of compare-mitsuba.sh).

Every renderer runs in its own process, alternately (Eclat, Mitsuba scalar_rgb,
Mitsuba llvm_ad_rgb, Eclat, ...) for several rounds, so machine load hits all
of them alike. Reported per renderer: the median over the rounds of the
whole-process wall time (and, for Mitsuba, of the in-process render time:
`mi.render` plus evaluation, without Python start-up and scene loading),
samples/s from the render time, and the relative MSE against Tungsten's
reference (computed by `eclat compare`, the reference box-downsampled).

Pixel filter (`--filter`, default `box`): Tungsten's reference is a 1024²
render that `eclat compare` box-downsamples, so each 256² reference pixel is a
box average. The scenes ask for a tent filter of radius 1 pixel, which blurs
every edge of a 256² image relative to that: against the reference a tent
image levels off at a relative MSE of about 0.025 at any spp (measured:
0.0256 at 128 spp, against 0.0020 for a 0.5-pixel box filter), so the
error column would measure the filter, not the renderer. By default both
renderers therefore render copies of their scene files with a 0.5-pixel box
filter (written to the temporary directory); `--filter scene` keeps the
files' tent filter.

Eclat runs twice per round: with its defaults, and with `--rr-depth 1`
(pbrt-v4's Russian roulette, from the second scattering event), which is
cheaper per sample and noisier; the table has a row for each.

Equal-time error: Eclat is rendered again with the spp that fits into each
Mitsuba variant's median render time (spp scaled by the time ratio, at least
1), and its relative MSE at that budget is measured, not extrapolated.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

MITSUBA_CHILD = r"""
import sys, time, json
variant, xml, res, spp, max_depth, threads, out = sys.argv[1:8]
t0 = time.perf_counter()
import mitsuba as mi
import drjit as dr
mi.set_variant(variant)
dr.set_thread_count(int(threads))
scene = mi.load_file(xml, resx=int(res), resy=int(res), spp=int(spp), max_depth=int(max_depth))
t1 = time.perf_counter()
img = mi.render(scene, spp=int(spp))
dr.eval(img)
dr.sync_thread()
t2 = time.perf_counter()
mi.util.write_bitmap(out, img)
t3 = time.perf_counter()
print(json.dumps({"load": t1 - t0, "render": t2 - t1, "write": t3 - t2}))
"""


def run_eclat(eclat, scene, res, spp, max_depth, threads, out, extra=()):
    cmd = [eclat, "render", scene, "--resolution", f"{res}x{res}", "--spp", str(spp),
           "--max-depth", str(max_depth), "--threads", str(threads), "-o", out, "--no-png", "-q", *extra]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def run_mitsuba(python, variant, xml, res, spp, max_depth, threads, out):
    cmd = [python, "-c", MITSUBA_CHILD, variant, xml, str(res), str(spp), str(max_depth), str(threads), out]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    info = json.loads(r.stdout.strip().splitlines()[-1])
    return wall, info["render"]


def box_filter_copies(pbrt, xml, tmp):
    """Copies of both scene files with a 0.5-pixel box pixel filter."""
    src = open(pbrt).read()
    start = src.index("PixelFilter")
    end = src.index("Film", start)
    out_pbrt = os.path.join(tmp, "scene-v4-box.pbrt")
    with open(out_pbrt, "w") as f:
        f.write(src[:start] + 'PixelFilter "box"\n    "float xradius" [ 0.5 ]\n    "float yradius" [ 0.5 ]\n' + src[end:])
    src = open(xml).read()
    if '<rfilter type="tent" />' not in src:
        sys.exit(f"{xml}: expected a tent rfilter to replace")
    out_xml = os.path.join(tmp, "scene_v3-box.xml")
    with open(out_xml, "w") as f:
        f.write(src.replace('<rfilter type="tent" />', '<rfilter type="box" />'))
    return out_pbrt, out_xml


def rel_mse(eclat, image, reference):
    r = subprocess.run([eclat, "compare", image, reference, "--json"], check=True, capture_output=True, text=True)
    return json.loads(r.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--eclat", required=True)
    ap.add_argument("--python", default=sys.executable, help="Python with mitsuba installed")
    ap.add_argument("--scenes", required=True, help="directory with scene-v4.pbrt, scene_v3.xml, TungstenRender.exr")
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--maxdepth", type=int, default=7, help="pbrt maxdepth; Mitsuba gets max_depth = this + 1")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--filter", choices=["box", "scene"], default="box",
                    help="pixel filter: a 0.5-pixel box like the box-downsampled reference (default), or the scenes' own tent")
    a = ap.parse_args()

    pbrt = os.path.join(a.scenes, "scene-v4.pbrt")
    xml = os.path.join(a.scenes, "scene_v3.xml")
    ref = os.path.join(a.scenes, "TungstenRender.exr")
    tmp = tempfile.mkdtemp(prefix="eclat-vs-mitsuba-")
    if a.filter == "box":
        pbrt, xml = box_filter_copies(pbrt, xml, tmp)
    variants = ["scalar_rgb", "llvm_ad_rgb"]
    res, spp, md, th = a.resolution, a.spp, a.maxdepth, a.threads
    # Eclat twice: its defaults, and with pbrt-v4's Russian roulette (from the
    # second scattering event), cheaper per sample and noisier.
    eclats = {"eclat": [], "eclat-rr1": ["--rr-depth", "1"]}
    out = {k: os.path.join(tmp, f"{k}.exr") for k in eclats}
    out.update({v: os.path.join(tmp, f"mitsuba-{v}.exr") for v in variants})

    # Warm-up (page cache, LLVM kernel cache); not timed.
    run_eclat(a.eclat, pbrt, res, 1, md, th, out["eclat"])
    for v in variants:
        run_mitsuba(a.python, v, xml, res, 1, md + 1, th, out[v])

    wall = {k: [] for k in out}
    render = {k: [] for k in out}
    for r in range(a.rounds):
        for k, extra in eclats.items():
            t = run_eclat(a.eclat, pbrt, res, spp, md, th, out[k], extra)
            wall[k].append(t)
            render[k].append(t)
        for v in variants:
            w, rt = run_mitsuba(a.python, v, xml, res, spp, md + 1, th, out[v])
            wall[v].append(w)
            render[v].append(rt)
        print(f"round {r + 1}/{a.rounds}: " + ", ".join(f"{k} {wall[k][-1]:.2f} s" for k in out), file=sys.stderr)

    med_wall = {k: statistics.median(x) for k, x in wall.items()}
    med_render = {k: statistics.median(x) for k, x in render.items()}
    err = {k: rel_mse(a.eclat, p, ref)["relative_mse"] for k, p in out.items()}

    # Equal time: Eclat with the spp that fits each Mitsuba variant's render time.
    eq = {}
    for k, extra in eclats.items():
        for v in variants:
            spp_eq = max(1, int(spp * med_render[v] / med_wall[k]))
            p = os.path.join(tmp, f"{k}-eqtime-{v}.exr")
            t = run_eclat(a.eclat, pbrt, res, spp_eq, md, th, p, extra)
            eq[(k, v)] = {"spp": spp_eq, "time": t, "rel_mse": rel_mse(a.eclat, p, ref)["relative_mse"]}

    samples = res * res * spp
    print()
    print(f"Cornell box {res}x{res}, {spp} spp, pbrt maxdepth {md} (Mitsuba max_depth {md + 1}), "
          f"{th} threads, median of {a.rounds} alternating rounds, "
          f"{'0.5-pixel box filter' if a.filter == 'box' else 'tent filter of the scene files'}")
    print()
    print("| renderer | process time | render time | samples/s | Eclat time / this | rel. MSE vs Tungsten |")
    print("|---|---|---|---|---|---|")
    for k in out:
        name = {"eclat": "Eclat", "eclat-rr1": "Eclat `--rr-depth 1`"}.get(k, f"Mitsuba 3.9.1 `{k}`")
        ratio = med_wall["eclat"] / med_render[k]
        print(f"| {name} | {med_wall[k]:.2f} s | {med_render[k]:.2f} s | {samples / med_render[k] / 1e6:.2f} M "
              f"| {ratio:.2f} | {err[k]:.5f} |")
    print()
    print("Equal-time error (Eclat re-rendered with the spp that fits the Mitsuba variant's render time):")
    print()
    print("| Eclat | budget | Eclat spp | Eclat time | Eclat rel. MSE | Mitsuba rel. MSE | Eclat lower |")
    print("|---|---|---|---|---|---|---|")
    for (k, v), e in eq.items():
        print(f"| {' '.join(eclats[k]) or 'defaults'} | Mitsuba `{v}` render time {med_render[v]:.2f} s | {e['spp']} "
              f"| {e['time']:.2f} s | {e['rel_mse']:.5f} | {err[v]:.5f} | {'yes' if e['rel_mse'] < err[v] else 'no'} |")
    print()
    met = lambda ok: "met" if ok else "NOT met"
    for k in eclats:
        print(f"Targets, Eclat {' '.join(eclats[k]) or 'defaults'}: process time <= 0.5x scalar_rgb render time: "
              f"{met(med_wall[k] <= 0.5 * med_render['scalar_rgb'])}; "
              f"<= 1.0x llvm_ad_rgb render time: {met(med_wall[k] <= med_render['llvm_ad_rgb'])}; "
              f"error at equal spp no worse than both: {met(err[k] <= min(err[v] for v in variants))}; "
              f"lower error at equal time than both: {met(all(eq[(k, v)]['rel_mse'] < err[v] for v in variants))}.")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"wall": wall, "render": render, "rel_mse": err,
                       "equal_time": {f"{k} {v}": e for (k, v), e in eq.items()}}, f, indent=1)


if __name__ == "__main__":
    main()
