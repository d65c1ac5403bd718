//! Radiosity: the diffuse, view-independent solution of the rendering equation.
//!
//! `Bᵢ = Eᵢ + ρᵢ Σⱼ Fᵢⱼ Bⱼ` over elements, solved in radiance units
//! (`B/π`), so the solution can be displayed and compared with the path
//! tracer directly. The pipeline: [`mesh`] (patches → elements),
//! [`form_factor`] (three ways), [`solve`] (gathering and shooting), then
//! display and export.

pub mod display;
pub mod export;
pub mod form_factor;
pub mod glb;
pub mod hierarchical;
pub mod interpolate;
pub mod lit_mesh;
pub mod mesh;
pub mod solve;

pub use form_factor::{group_factor, point_to_polygon, FormFactorMethod, FormFactors};
pub use mesh::{Element, Patch, PatchGrid, RadiosityMesh, Subdivision, NO_INSTANCE};
pub use solve::{ConvergenceRecord, RowSource, Solution, SolveOptions, Solver};

/// Errors of the radiosity pipeline (bad input geometry, impossible settings).
#[derive(Debug, thiserror::Error)]
pub enum RadiosityError {
    /// The scene or options cannot be solved; the message says why.
    #[error("{message}")]
    Invalid {
        /// One-line description.
        message: String,
    },
}
