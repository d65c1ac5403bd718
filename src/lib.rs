//! # Eclat
//!
//! A physically based global-illumination renderer that solves the rendering
//! equation `L = Le + R L` two ways: Monte-Carlo path tracing (unbiased) and
//! radiosity (diffuse, view-independent).
//!
//! Data flows one way: [`scene::load`] parses a file into a plain
//! [`scene::Scene`]; [`accel::Bvh`] and the integrators borrow it; the
//! [`film::Film`] collects samples and [`image`] writes them out.
// Audited `unsafe` exists only for run-time instruction-set dispatch (the
// calls of the render loop and the BVH traversal compiled for x86-64-v3,
// and of the 256-bit node test inside the latter, all after feature
// detection: `render::Isa`, `render::v3_enabled`) and for the BVH
// traversal stack, whose uninitialised entries are read only below the
// length `push` raised (`accel::TraversalStack::pop`), and for the
// huge-page mapping of large BVH arrays (`accel::pages::PageVec`: mmap,
// madvise, the slice view, munmap).
#![deny(unsafe_code)]
// `!(x > 0.0)` is the idiom that also rejects NaN; we use it on purpose.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accel;
pub mod camera;
pub mod film;
pub mod geometry;
pub mod image;
pub mod integrator;
pub mod light;
pub mod material;
pub mod math;
pub mod radiosity;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod spectrum;
pub mod texture;
pub mod viewer;
