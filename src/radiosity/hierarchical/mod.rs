//! Hierarchical radiosity (Hanrahan, Salzman & Aupperle 1991).
//!
//! Classical radiosity needs a form factor for every pair of `n` elements:
//! O(n²). Here every input patch is the root of a quadtree of elements
//! (`tree`), and energy travels along **links** between nodes at whatever
//! level is accurate enough: a link is split (its larger node subdivided)
//! while the BF oracle `ρ · B_source · F̂` exceeds `bf_epsilon` (relative to
//! the scene's mean radiance) and the node is larger than `min_area`, so large
//! distant or dim interactions stay at coarse levels and the number of links
//! grows about linearly with the number of leaves.
//!
//! One solve: link every pair of facing patches, then alternate
//! * **gathering** — each node collects `Σ f · B(source)` over its links —
//!   and **push–pull** — gathered radiance is pushed down to the leaves,
//!   `B_leaf = E + ρ · (sum of gathers on the path from the root)`, and
//!   area-averaged back up — until the solution stops changing, and
//! * **refinement** — the oracle is re-evaluated on every link with the
//!   current radiosities, and split links are replaced by links to the four
//!   children (one level per pass) —
//!
//! until no link is split. Visibility per link is the unoccluded fraction of
//! a few stratified shadow rays between the two nodes. Every step is a pure
//! function of the input and the seed, done in node and link order, so the
//! result does not depend on the number of threads.

mod cluster;
mod link;
mod occluders;
mod tree;

pub use cluster::{is_cluster, Cluster, Clusters, CLUSTER};
pub use link::Link;
pub use occluders::{Occluders, Owner, PatchOccluders, SceneOccluders};
pub use tree::{Contact, Hierarchy, Node};

use self::cluster::{pull_clusters, push_clusters, radiance_of, refine_cluster_link};
use self::link::{oracle, LinkContext, Split};
use super::mesh::{Element, Patch, PatchGrid};
use super::{RadiosityError, RadiosityMesh};
use crate::spectrum::Rgb;
use rayon::prelude::*;
use std::collections::HashMap;
use std::time::Instant;

/// Settings of a hierarchical solve.
#[derive(Clone, Copy, Debug)]
pub struct HierarchicalOptions {
    /// Refine links whose estimated radiance error exceeds this fraction of
    /// the scene's mean radiance (area-weighted over all surfaces).
    pub bf_epsilon: f32,
    /// Nodes of at most this area (scene units²) are not subdivided.
    pub min_area: f32,
    /// Shadow rays per link.
    pub visibility_rays: u32,
    /// Gathering stops when an iteration changes the reflected power by
    /// less than this fraction of the emitted power.
    pub tolerance: f64,
    /// Cap on refinement passes.
    pub max_refinements: usize,
    /// Seed of the visibility rays.
    pub seed: u64,
    /// Also refine on Hanrahan's plain BF product `ρ · B_src · F` (not
    /// only on the errors the spreads measure): more links, more robust.
    pub bf_plain: bool,
    /// Start from a volume hierarchy over the patches and one self-link of
    /// its root (see [`Clusters`]) instead of linking every pair of patches.
    pub clustering: bool,
}

impl Default for HierarchicalOptions {
    fn default() -> Self {
        HierarchicalOptions {
            bf_epsilon: 1e-3,
            min_area: 1e-4,
            visibility_rays: 4,
            tolerance: 1e-4,
            max_refinements: 32,
            seed: 0,
            bf_plain: false,
            clustering: false,
        }
    }
}

/// What one refinement pass produced.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct RefinementRecord {
    /// Pass number (0 = the initial linking).
    pub pass: usize,
    /// Links after the pass.
    pub links: usize,
    /// Leaf elements after the pass.
    pub leaves: usize,
    /// Links split in this pass.
    pub split: usize,
    /// Links with a cluster at one end or both.
    pub cluster_links: usize,
    /// Seconds spent making this pass's links (pass 0: the initial linking;
    /// with clustering, pass 1 holds the top-down linking from the root).
    pub refine_seconds: f64,
    /// Gathering iterations of the solve that followed.
    pub iterations: usize,
    /// Seconds since the start.
    pub time: f64,
}

/// A hierarchical radiosity solution.
#[derive(Clone, Debug)]
pub struct HierarchicalSolution {
    /// The refined element hierarchy.
    pub hierarchy: Hierarchy,
    /// The final links.
    pub links: Vec<Link>,
    /// Radiance of every node (leaves: the solution; interior: area averages).
    pub radiance: Vec<Rgb>,
    /// Radiance of every cluster (area average of its contents).
    pub cluster_radiance: Vec<Rgb>,
    /// One record per refinement pass.
    pub log: Vec<RefinementRecord>,
}

impl HierarchicalSolution {
    /// Number of leaf elements.
    pub fn leaf_count(&self) -> usize {
        self.hierarchy.nodes.iter().filter(|n| n.is_leaf()).count()
    }

    /// Approximate memory of nodes, links and radiances, in bytes.
    pub fn memory_bytes(&self) -> usize {
        self.hierarchy.nodes.len() * (std::mem::size_of::<Node>() + 2 * std::mem::size_of::<Rgb>())
            + self.links.len() * std::mem::size_of::<Link>()
            + self.hierarchy.clusters.memory_bytes()
    }

    /// Number of links with a cluster at one end or both.
    pub fn cluster_link_count(&self) -> usize {
        self.links.iter().filter(|l| is_cluster(l.recv) || is_cluster(l.src)).count()
    }

    /// The leaves as a [`RadiosityMesh`] (one patch per input patch, its
    /// leaves as elements, corners shared within the patch) with their
    /// radiance, for display and export like a classical solution.
    pub fn leaf_mesh(&self) -> (RadiosityMesh, Vec<Rgb>) {
        let h = &self.hierarchy;
        let mut mesh = RadiosityMesh::default();
        let mut radiance = Vec::new();
        let leaves = h.leaves();
        let mut k = 0;
        for root in 0..h.roots {
            let r = &h.nodes[root];
            let e0 = mesh.elements.len() as u32;
            let v0 = mesh.vertices.len() as u32;
            let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
            while k < leaves.len() && h.nodes[leaves[k] as usize].patch == root as u32 {
                let n = &h.nodes[leaves[k] as usize];
                let mut vertex_ids = [0u32; 4];
                for (c, id) in n.polygon().iter().zip(&mut vertex_ids) {
                    let key = [c.x.to_bits(), c.y.to_bits(), c.z.to_bits()];
                    *id = *ids.entry(key).or_insert_with(|| {
                        mesh.vertices.push(*c);
                        mesh.vertices.len() as u32 - 1
                    });
                }
                mesh.elements.push(Element {
                    patch: root as u32,
                    corners: n.corners,
                    vertex_ids,
                    n_corners: n.n_corners,
                    center: n.center,
                    normal: n.normal,
                    area: n.area,
                });
                radiance.push(self.radiance[leaves[k] as usize]);
                k += 1;
            }
            mesh.patches.push(Patch {
                shape: h.shape[root],
                instance: h.instance[root],
                corners: r.corners,
                n_corners: r.n_corners,
                normal: r.normal,
                area: r.area,
                reflectance: h.reflectance[root],
                emission: h.emission[root],
                elements: e0..mesh.elements.len() as u32,
                vertices: v0..mesh.vertices.len() as u32,
                grid: PatchGrid::Adaptive,
            });
        }
        (mesh, radiance)
    }
}

/// Solves `patches` (the patches of a [`RadiosityMesh`]; its own element
/// subdivision is not used) hierarchically. `observer` sees every
/// refinement pass with the current solution (for progress and snapshots).
pub fn solve_hierarchical(
    patches: &RadiosityMesh,
    opts: &HierarchicalOptions,
    observer: &mut dyn FnMut(&RefinementRecord, &HierarchicalSolution),
) -> Result<HierarchicalSolution, RadiosityError> {
    solve_hierarchical_in(patches, &PatchOccluders::new(patches), opts, observer)
}

/// [`solve_hierarchical`] with shadow rays traced against `occluders`: a
/// [`SceneOccluders`] traces an instanced scene through its shared object
/// BVHs instead of world-space copies of every instance.
pub fn solve_hierarchical_in(
    patches: &RadiosityMesh,
    occluders: &dyn Occluders,
    opts: &HierarchicalOptions,
    observer: &mut dyn FnMut(&RefinementRecord, &HierarchicalSolution),
) -> Result<HierarchicalSolution, RadiosityError> {
    if !(opts.bf_epsilon > 0.0) || !opts.bf_epsilon.is_finite() {
        return Err(RadiosityError::Invalid {
            message: format!("bf-epsilon must be positive, got {}", opts.bf_epsilon),
        });
    }
    if !(opts.min_area >= 0.0) {
        return Err(RadiosityError::Invalid {
            message: format!("min-area must not be negative, got {}", opts.min_area),
        });
    }
    let t0 = Instant::now();
    let hierarchy = Hierarchy::from_patches(patches);
    if hierarchy.roots == 0 {
        return Err(RadiosityError::Invalid { message: "the scene has no patches".into() });
    }
    let occ = occluders;
    let le_max = hierarchy.emission.iter().map(|e| e.max_component()).fold(0.0f32, f32::max);
    let scale = if le_max > 0.0 { le_max } else { 1.0 };
    let emitted_power: f64 = (0..hierarchy.roots)
        .map(|i| hierarchy.nodes[i].area as f64 * hierarchy.emission[i].max_component() as f64)
        .sum::<f64>()
        .max(f64::MIN_POSITIVE);

    // Parts of patches covered by geometry resting on them are split off
    // and left out (see [`Contact`]).
    let mut hierarchy = hierarchy;
    let contact_distance = 1e-4 * patch_diagonal(patches);
    for root in 0..hierarchy.roots as u32 {
        mark_contact(&mut hierarchy, occ, root, contact_distance, opts.min_area);
    }
    let frontier = free_frontier(&hierarchy);
    let clusters = if opts.clustering { Clusters::build(&hierarchy, &frontier) } else { None };
    let links: Vec<Link> = if let Some(c) = clusters {
        // Clustering: one self-link of the root cluster, refined top-down
        // by the first refinement pass.
        hierarchy.clusters = c;
        vec![Link { recv: CLUSTER, src: CLUSTER, f: 0.0, v: 1.0, fu: f32::INFINITY, df: 0.0 }]
    } else {
        // Initial linking: every ordered pair of facing free nodes of the
        // frontier (the patches themselves unless something rests on them).
        let ctx = LinkContext { h: &hierarchy, occ, rays: opts.visibility_rays, seed: opts.seed };
        frontier
            .par_iter()
            .flat_map_iter(|&r| {
                let ctx = &ctx;
                frontier.iter().filter_map(move |&s| ctx.link(r, s))
            })
            .collect()
    };
    let n = hierarchy.nodes.len();
    let mut sol = HierarchicalSolution {
        hierarchy,
        links,
        radiance: vec![Rgb::ZERO; n],
        cluster_radiance: Vec::new(),
        log: Vec::new(),
    };
    let mut pass = 0;
    let mut split = 0;
    // Pass 0's links come from the initial linking.
    let mut refine_seconds = t0.elapsed().as_secs_f64();
    let mut last = false;
    loop {
        let iterations = gather_to_convergence(&mut sol, opts.tolerance, emitted_power);
        let rec = RefinementRecord {
            pass,
            links: sol.links.len(),
            leaves: sol.leaf_count(),
            split,
            cluster_links: sol.cluster_link_count(),
            iterations,
            refine_seconds,
            time: t0.elapsed().as_secs_f64(),
        };
        sol.log.push(rec);
        observer(&rec, &sol);
        if last || pass >= opts.max_refinements {
            break;
        }
        // ε is relative to the mean radiance of the scene (area-weighted over
        // the patches, emitters included): errors are judged against what
        // the surfaces actually show, not against a small bright light.
        let (mut sum, mut area) = (0.0f64, 0.0f64);
        for i in 0..sol.hierarchy.roots {
            let a = sol.hierarchy.nodes[i].area as f64;
            sum += a * sol.radiance[i].max_component() as f64;
            area += a;
        }
        let mean = if area > 0.0 { (sum / area) as f32 } else { 0.0 };
        let epsilon = opts.bf_epsilon * if mean > 0.0 { mean } else { scale };
        let t_refine = Instant::now();
        split = refine(&mut sol, occ, opts, epsilon);
        refine_seconds = t_refine.elapsed().as_secs_f64();
        if split == 0 {
            break;
        }
        // The last passes split a handful of links each and cost a full
        // oracle sweep: once a pass splits under 0.1 % of the links, solve
        // with them and stop.
        last = (split as f64) < 1e-3 * sol.links.len() as f64;
        pass += 1;
    }
    Ok(sol)
}

/// Diagonal of the bounding box of all patches of `mesh` (1 when empty):
/// the scale of the contact probes and of the CLI's default `min_area`.
pub fn patch_diagonal(mesh: &RadiosityMesh) -> f32 {
    let mut lo = crate::math::Vec3::splat(f32::INFINITY);
    let mut hi = crate::math::Vec3::splat(f32::NEG_INFINITY);
    for p in &mesh.patches {
        for &c in &p.corners[..p.n_corners as usize] {
            lo = lo.min(c);
            hi = hi.max(c);
        }
    }
    if lo.x <= hi.x {
        (hi - lo).length()
    } else {
        1.0
    }
}

/// Classifies node `i` by probes on a 5×5 grid and at its (slightly inset)
/// corners: is a surface of another shape within `distance` of the point,
/// on either side (a box's bottom lying on the floor)? All covered →
/// covered, none → free, some → mixed, subdivided and its children
/// classified (down to `min_area`, where the majority decides).
fn mark_contact(h: &mut Hierarchy, occ: &dyn Occluders, i: u32, distance: f32, min_area: f32) {
    let n = h.nodes[i as usize];
    let own = (h.shape[n.patch as usize], h.instance[n.patch as usize]);
    // A 5×5 grid (cell centres) plus the inset corners.
    let mut points: Vec<crate::math::Vec3> =
        (0..25).map(|k| n.point_at(((k % 5) as f32 + 0.5) / 5.0, ((k / 5) as f32 + 0.5) / 5.0)).collect();
    points.extend(n.polygon().iter().map(|&c| c + 0.05 * (n.center - c)));
    let blocked = points
        .iter()
        .filter(|&&p| {
            let ray = crate::geometry::Ray::new(p - n.normal * distance, n.normal);
            occ.occluded_by_other(&ray, 2.0 * distance, own)
        })
        .count();
    let state = if blocked == 0 {
        Contact::Free
    } else if blocked == points.len() {
        Contact::Covered
    } else if n.area * 0.25 >= min_area && n.level < 20 {
        Contact::Mixed
    } else if 2 * blocked > points.len() {
        Contact::Covered
    } else {
        Contact::Free
    };
    h.contact[i as usize] = state;
    if state == Contact::Mixed {
        h.subdivide(i);
        for c in h.children(i) {
            mark_contact(h, occ, c, distance, min_area);
        }
    }
}

/// The free nodes nearest the roots (below mixed ones), in node order.
fn free_frontier(h: &Hierarchy) -> Vec<u32> {
    let mut out = Vec::new();
    let mut stack: Vec<u32> = (0..h.roots as u32).rev().collect();
    while let Some(i) = stack.pop() {
        match h.contact[i as usize] {
            Contact::Free => out.push(i),
            Contact::Covered => {}
            Contact::Mixed => stack.extend(h.children(i).rev()),
        }
    }
    out
}

/// Jacobi gathering with push–pull until the power the last iteration
/// changed (`Σ A |ΔB|` over leaves) is below `tol` times the emitted power,
/// the classical solvers' measure; returns the number of iterations.
fn gather_to_convergence(sol: &mut HierarchicalSolution, tol: f64, emitted_power: f64) -> usize {
    let n = sol.hierarchy.nodes.len();
    sol.radiance.resize(n, Rgb::ZERO);
    // Links are sorted by receiver: gather each receiver's run in parallel.
    let runs = receiver_runs(&sol.links);
    let mut gathered = vec![Rgb::ZERO; n];
    let mut gathered_c = vec![Rgb::ZERO; sol.hierarchy.clusters.clusters.len()];
    if sol.cluster_radiance.len() != gathered_c.len() {
        pull_clusters(&sol.hierarchy, &sol.radiance, &mut sol.cluster_radiance);
    }
    for it in 1..=1000 {
        let (b, bc) = (&sol.radiance, &sol.cluster_radiance);
        let links = &sol.links;
        let sums: Vec<(u32, Rgb)> = runs
            .par_iter()
            .map(|r| {
                let mut acc = Rgb::ZERO;
                for l in &links[r.clone()] {
                    acc += radiance_of(b, bc, l.src) * l.f;
                }
                (links[r.start].recv, acc)
            })
            .collect();
        gathered.iter_mut().for_each(|g| *g = Rgb::ZERO);
        gathered_c.iter_mut().for_each(|g| *g = Rgb::ZERO);
        for (i, g) in sums {
            if is_cluster(i) {
                gathered_c[(i & !CLUSTER) as usize] = g;
            } else {
                gathered[i as usize] = g;
            }
        }
        push_clusters(&sol.hierarchy.clusters, &mut gathered_c, &mut gathered);
        let h = &sol.hierarchy;
        let new: Vec<Vec<(u32, Rgb)>> =
            (0..h.roots as u32).into_par_iter().map(|r| push_pull(h, &gathered, r)).collect();
        let mut change = 0.0f64;
        for list in new {
            for (i, v) in list {
                let old = sol.radiance[i as usize];
                let node = &sol.hierarchy.nodes[i as usize];
                if node.is_leaf() {
                    change += node.area as f64 * (v.max_component() - old.max_component()).abs() as f64;
                }
                sol.radiance[i as usize] = v;
            }
        }
        pull_clusters(&sol.hierarchy, &sol.radiance, &mut sol.cluster_radiance);
        if change <= tol * emitted_power {
            return it;
        }
    }
    1000
}

/// Ranges of `links` with the same receiver.
fn receiver_runs(links: &[Link]) -> Vec<std::ops::Range<usize>> {
    let mut runs = Vec::new();
    let mut start = 0;
    for k in 1..=links.len() {
        if k == links.len() || links[k].recv != links[start].recv {
            if k > start {
                runs.push(start..k);
            }
            start = k;
        }
    }
    runs
}

/// Push–pull over the tree of `root`: returns every node's new radiance.
fn push_pull(h: &Hierarchy, gathered: &[Rgb], root: u32) -> Vec<(u32, Rgb)> {
    let patch = h.nodes[root as usize].patch as usize;
    let (rho, e) = (h.reflectance[patch], h.emission[patch]);
    let mut out = Vec::new();
    let _ = push_pull_rec(h, gathered, root, Rgb::ZERO, rho, e, &mut out);
    out
}

/// Pushes `down` (gathered by the ancestors) into node `i` and returns its
/// pulled-up radiance and free area (covered parts count for nothing);
/// depth is bounded by the subdivision, so recursion is shallow.
fn push_pull_rec(
    h: &Hierarchy,
    gathered: &[Rgb],
    i: u32,
    down: Rgb,
    rho: Rgb,
    e: Rgb,
    out: &mut Vec<(u32, Rgb)>,
) -> (Rgb, f32) {
    let g = down + gathered[i as usize];
    let node = &h.nodes[i as usize];
    let (b, area) = if h.contact[i as usize] == Contact::Covered {
        (Rgb::ZERO, 0.0)
    } else if node.is_leaf() {
        (e + rho * g, node.area)
    } else {
        let mut acc = Rgb::ZERO;
        let mut area = 0.0f32;
        for c in h.children(i) {
            let (bc, ac) = push_pull_rec(h, gathered, c, g, rho, e, out);
            acc += bc * ac;
            area += ac;
        }
        (if area > 0.0 { acc * (1.0 / area) } else { Rgb::ZERO }, area)
    };
    out.push((i, b));
    (b, area)
}

/// One refinement pass: evaluates the oracle on every link, subdivides the
/// chosen nodes (in node order) and replaces split links by links to the
/// children. Returns the number of split links.
fn refine(sol: &mut HierarchicalSolution, occ: &dyn Occluders, opts: &HierarchicalOptions, epsilon: f32) -> usize {
    // Cluster links first (they only reach clusters and frontier nodes,
    // which subdivision below does not change), recursively in one pass.
    let (cluster_links, surface_links): (Vec<Link>, Vec<Link>) =
        sol.links.iter().partition(|l| is_cluster(l.recv) || is_cluster(l.src));
    sol.links = surface_links;
    let (mut from_clusters, cluster_split) = if cluster_links.is_empty() {
        (Vec::new(), 0)
    } else {
        let ctx = LinkContext { h: &sol.hierarchy, occ, rays: opts.visibility_rays, seed: opts.seed };
        let (b, bc) = (&sol.radiance, &sol.cluster_radiance);
        let parts: Vec<(Vec<Link>, bool)> = cluster_links
            .par_iter()
            .map(|l| {
                let mut out = Vec::new();
                let split = refine_cluster_link(&ctx, b, bc, l.recv, l.src, Some(l), epsilon, &mut out);
                (out, split)
            })
            .collect();
        // Counted as the links the splits produced: one root self-link
        // becomes thousands, and the early stop must not take that for
        // a pass that changed little.
        let split = parts.iter().filter(|p| p.1).map(|p| p.0.len()).sum();
        (parts.into_iter().flat_map(|p| p.0).collect::<Vec<Link>>(), split)
    };
    let split = refine_surfaces(sol, occ, opts, epsilon);
    sol.links.append(&mut from_clusters);
    sol.links.par_sort_unstable_by_key(|l| ((l.recv as u64) << 32) | l.src as u64);
    split + cluster_split
}

/// Quadtree levels on which [`receiver_budget`] applies.
const BUDGET_LEVELS: u8 = 6;

/// The oracle bounds each link's error, but a receiver's leaves inherit the
/// errors of *all* its links, and those add up with one sign: a coarse
/// ceiling node linked to dozens of floor pieces, each partly hidden by the
/// light fixture under it, hands every leaf the same visibility, spreading
/// the fixture's shadow (measured: the ceiling above the fixture 35× too
/// bright, around it 11 % too dark), while each link alone is under ε. So
/// on coarse receivers (the top [`BUDGET_LEVELS`] levels of a patch, where
/// such errors are large and links few) the errors a receiver keeps are
/// also summed, `ρ·B_src·ΔF` plus, for partly visible links, `ρ·B_src·F`;
/// while the sum exceeds `epsilon`, its largest links are split at the
/// receiver.
fn receiver_budget(sol: &HierarchicalSolution, mut decisions: Vec<Split>, min_area: f32, epsilon: f32) -> Vec<Split> {
    let h = &sol.hierarchy;
    let b = &sol.radiance;
    let runs = receiver_runs(&sol.links);
    let extra: Vec<Vec<usize>> = runs
        .par_iter()
        .map(|run| {
            let r = &h.nodes[sol.links[run.start].recv as usize];
            if r.area <= min_area || r.level >= BUDGET_LEVELS {
                return Vec::new();
            }
            let rho = h.reflectance[r.patch as usize].max_component();
            let mut errs: Vec<(f32, usize)> = run
                .clone()
                .filter(|&k| decisions[k] == Split::Keep)
                .map(|k| {
                    let l = &sol.links[k];
                    let partial = if l.v < 1.0 { l.fu } else { 0.0 };
                    (rho * b[l.src as usize].max_component() * (l.df + partial), k)
                })
                .collect();
            let mut total: f32 = errs.iter().map(|e| e.0).sum();
            if total <= epsilon {
                return Vec::new();
            }
            errs.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            let mut out = Vec::new();
            for (e, k) in errs {
                if total <= epsilon {
                    break;
                }
                total -= e;
                out.push(k);
            }
            out
        })
        .collect();
    for k in extra.into_iter().flatten() {
        decisions[k] = Split::Receiver;
    }
    decisions
}

/// Refinement of the links between quadtree nodes (see [`refine`]).
fn refine_surfaces(
    sol: &mut HierarchicalSolution,
    occ: &dyn Occluders,
    opts: &HierarchicalOptions,
    epsilon: f32,
) -> usize {
    let decisions: Vec<Split> = {
        let h = &sol.hierarchy;
        let b = &sol.radiance;
        let ctx = LinkContext { h, occ, rays: opts.visibility_rays, seed: opts.seed ^ 0x5eed };
        sol.links
            .par_iter()
            .map(|l| {
                let (r, s) = (&h.nodes[l.recv as usize], &h.nodes[l.src as usize]);
                let rho = h.reflectance[r.patch as usize].max_component();
                let db = ctx.source_split_change(b, l, epsilon / rho.max(1e-6));
                oracle(r, s, l, rho, b[l.src as usize].max_component(), db, epsilon, opts.min_area, opts.bf_plain)
            })
            .collect()
    };
    let decisions = receiver_budget(sol, decisions, opts.min_area, epsilon);
    let split = decisions.iter().filter(|d| **d != Split::Keep).count();
    if split == 0 {
        return 0;
    }
    let mut to_split: Vec<u32> = sol
        .links
        .iter()
        .zip(&decisions)
        .filter_map(|(l, d)| match d {
            Split::Keep => None,
            Split::Receiver => Some(l.recv),
            Split::Source => Some(l.src),
        })
        .collect();
    to_split.sort_unstable();
    to_split.dedup();
    for i in to_split {
        sol.hierarchy.subdivide(i);
    }
    let h = &sol.hierarchy;
    let ctx = LinkContext { h, occ, rays: opts.visibility_rays, seed: opts.seed };
    let links: Vec<Link> = sol
        .links
        .par_iter()
        .zip(decisions.par_iter())
        .flat_map_iter(|(l, d)| {
            let ctx = &ctx;
            let l = *l;
            let children = match d {
                Split::Keep => 0..0,
                Split::Receiver => h.children(l.recv),
                Split::Source => h.children(l.src),
            };
            let keep = (*d == Split::Keep).then_some(l);
            keep.into_iter().chain(children.filter_map(move |c| match d {
                Split::Receiver => ctx.link(c, l.src),
                _ => ctx.link(l.recv, c),
            }))
        })
        .collect();
    sol.links = links;
    let n = sol.hierarchy.nodes.len();
    // New nodes start from their parent's radiance (a good initial guess).
    let old = sol.radiance.len();
    sol.radiance.resize(n, Rgb::ZERO);
    for i in 0..old as u32 {
        for c in sol.hierarchy.children(i) {
            if c as usize >= old {
                sol.radiance[c as usize] = sol.radiance[i as usize];
            }
        }
    }
    split
}
