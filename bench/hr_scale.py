#!/usr/bin/env python3
"""Scale benchmark of hierarchical radiosity: a room with N floating cubes.

Writes `room-N.pbrt` (a 10 x 4 x 10 room, one ceiling light, N cubes of side
0.12 on a jittered 3-D grid, one shape per cube: s = 6 N + 7 input patches),
solves it with `eclat radiosity --method hierarchical`, with and without
`--clustering`, and prints one table row per run from the JSON log:
input patches s, links after the first refinement pass, time to the end of
that pass, final leaves and links, total solve time and peak memory (RSS).

Usage (from the repository root, after `cargo build --release`):
    python3 bench/hr_scale.py [--sizes 100,1000,10000] [--plain-max 1000]
        [--bf-epsilon 0.05] [--out /tmp/hr-scale]
Runs without clustering only up to --plain-max cubes (their initial linking
is quadratic in s).
"""
import argparse, json, os, random, re, subprocess, sys, time

def write_room(path, n, seed=1, instanced=False):
    rng = random.Random(seed)
    W, H, D = 10.0, 4.0, 10.0
    out = []
    out.append('LookAt 5 2.2 0.2  5 1.6 5  0 1 0\nCamera "perspective" "float fov" [ 60 ]\n')
    out.append('Film "rgb" "integer xresolution" [ 64 ] "integer yresolution" [ 64 ] "string filename" "room.exr"\n')
    out.append('WorldBegin\n')
    out.append('Material "diffuse" "rgb reflectance" [ 0.7 0.7 0.7 ]\n')
    def quad(p0, p1, p2, p3):
        pts = " ".join("%g %g %g" % p for p in (p0, p1, p2, p3))
        return 'Shape "trianglemesh" "point3 P" [ %s ] "integer indices" [ 0 1 2 0 2 3 ]\n' % pts
    # Room, walls wound to face inward (eclat orients reflectors anyway).
    out.append(quad((0, 0, 0), (W, 0, 0), (W, 0, D), (0, 0, D)))
    out.append(quad((0, H, 0), (0, H, D), (W, H, D), (W, H, 0)))
    out.append(quad((0, 0, 0), (0, 0, D), (0, H, D), (0, H, 0)))
    out.append(quad((W, 0, 0), (W, H, 0), (W, H, D), (W, 0, D)))
    out.append(quad((0, 0, D), (W, 0, D), (W, H, D), (0, H, D)))
    out.append(quad((0, 0, 0), (0, H, 0), (W, H, 0), (W, 0, 0)))
    out.append('AttributeBegin\nAreaLightSource "diffuse" "rgb L" [ 20 20 20 ]\n')
    out.append(quad((4, H - 0.01, 4), (6, H - 0.01, 4), (6, H - 0.01, 6), (4, H - 0.01, 6)))
    out.append('AttributeEnd\n')
    # Cubes on a jittered grid of k^3 >= n cells inside [0.5, W-0.5] x [0.3, H-0.6] x [0.5, D-0.5].
    k = 1
    while k * k * (k // 2 + 1) < n:
        k += 1
    cells = [(i, j, l) for i in range(k) for j in range(k // 2 + 1) for l in range(k)]
    rng.shuffle(cells)
    a = 0.12
    idx = [0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5]
    if instanced:
        v = [(dx * a, dy * a, dz * a) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)]
        pts = " ".join("%.5f %.5f %.5f" % p for p in v)
        out.append('ObjectBegin "cube"\nShape "trianglemesh" "point3 P" [ %s ] "integer indices" [ %s ]\nObjectEnd\n'
                   % (pts, " ".join(map(str, idx))))
    sx, sy, sz = (W - 1.0) / k, (H - 0.9) / (k // 2 + 1), (D - 1.0) / k
    for (i, j, l) in cells[:n]:
        x = 0.5 + (i + rng.uniform(0.1, 0.9 - a / sx if a < sx else 0.1)) * sx
        y = 0.3 + (j + rng.uniform(0.1, 0.5)) * sy
        z = 0.5 + (l + rng.uniform(0.1, 0.9 - a / sz if a < sz else 0.1)) * sz
        if instanced:
            out.append('AttributeBegin Translate %.5f %.5f %.5f ObjectInstance "cube" AttributeEnd\n' % (x, y, z))
            continue
        v = [(x + dx * a, y + dy * a, z + dz * a) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)]
        pts = " ".join("%.5f %.5f %.5f" % p for p in v)
        out.append('Shape "trianglemesh" "point3 P" [ %s ] "integer indices" [ %s ]\n' % (pts, " ".join(map(str, idx))))
    with open(path, "w") as f:
        f.write("".join(out))

def run(eclat, scene, eps, clustering, outdir):
    tag = os.path.basename(scene)[:-5] + ("-clustered" if clustering else "-plain")
    img = os.path.join(outdir, tag + ".exr")
    cmd = ["/usr/bin/time", "-f", "%M", eclat, "radiosity", scene, "--method", "hierarchical",
           "--bf-epsilon", str(eps), "--resolution", "64x64", "--spp", "1", "-o", img,
           "--log", os.path.join(outdir, tag + ".json")]
    if clustering:
        cmd.append("--clustering")
    t = time.time()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.time() - t
    if p.returncode != 0:
        sys.exit("eclat failed: %s\n%s" % (" ".join(cmd), p.stderr))
    rss_mib = int(p.stderr.strip().splitlines()[-1]) / 1024
    log = json.load(open(os.path.join(outdir, tag + ".json")))
    m, passes = log["meta"], log["passes"]
    first = passes[1] if len(passes) > 1 else passes[0]
    return dict(patches=m["patches"], links1=first["links"], t1=first["time"], leaves=m["leaves"],
                links=m["links"], solve=m["solve_seconds"], rss=rss_mib, wall=wall)

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="100,1000,10000")
    ap.add_argument("--plain-max", type=int, default=1000)
    ap.add_argument("--bf-epsilon", type=float, default=0.05)
    ap.add_argument("--out", default="/tmp/hr-scale")
    ap.add_argument("--eclat", default="target/release/eclat")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    print("| cubes | patches s | clustering | links after pass 1 | time to pass 1 | leaves | links | solve | peak RSS |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in [int(x) for x in a.sizes.split(",")]:
        scene = os.path.join(a.out, "room-%d.pbrt" % n)
        write_room(scene, n)
        for clustering in (False, True):
            if not clustering and n > a.plain_max:
                continue
            r = run(a.eclat, scene, a.bf_epsilon, clustering, a.out)
            print("| %d | %d | %s | %d | %.2f s | %d | %d | %.2f s | %.0f MiB |" % (
                n, r["patches"], "yes" if clustering else "no", r["links1"], r["t1"], r["leaves"], r["links"],
                r["solve"], r["rss"]), flush=True)

if __name__ == "__main__":
    main()
