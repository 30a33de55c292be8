//! Typed errors of every layer, and the exit code each maps to
//! (`INTERFACES.md`: 1 verification disagreement, 2 bad input, 3 solver
//! could not finish; beyond it, 4 the closed-loop certificate failed).

use thiserror::Error;

/// A spec that cannot be used: the file, the JSON path of the key, and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{file}: {path}: {message}")]
pub struct SpecError {
    /// The spec file as given.
    pub file: String,
    /// JSON path of the offending key (`weights.r`, `model.discrete.a[1]`), or `(root)`.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

/// Why the mpQP solver stopped without a complete partition.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SolveError {
    /// More regions than `--max-regions`.
    #[error("region limit reached: more than {limit} critical regions (raise --max-regions)")]
    RegionLimit {
        /// The limit.
        limit: usize,
    },
    /// More time than `--time-limit`.
    #[error("time limit reached after {seconds:.1} s with {regions} regions (raise --time-limit)")]
    TimeLimit {
        /// The limit in seconds.
        seconds: f64,
        /// Regions found so far.
        regions: usize,
    },
    /// The search tree's construction would take more memory than its
    /// budget ([`crate::tree::TREE_MAX_BYTES`]).
    #[error(
        "the search tree of {regions} regions would need more than {bytes} bytes of polytopes; \
         check the partition alone with `mpcgen verify --partition-only`"
    )]
    TreeMemory {
        /// Bytes stored when it stopped.
        bytes: usize,
        /// Regions of the partition.
        regions: usize,
    },
    /// The vertex search tree passed its work budget
    /// ([`crate::tree::TreeBudget::max_side_tests`]).
    #[error("the vertex search tree of {regions} regions passed its budget of {tests} side tests")]
    TreeWork {
        /// Side tests computed when it stopped.
        tests: usize,
        /// Regions of the partition.
        regions: usize,
    },
    /// The condensed problem is too large to factor within the time limit
    /// (its dense least-distance form alone would take longer).
    #[error(
        "the condensed problem has {variables} decision variables and {constraints} constraints: \
         factoring it would take about {seconds:.0} s, more than --time-limit; an explicit law \
         of this size is out of reach (shorten the horizon or use fewer inputs)"
    )]
    TooLarge {
        /// Decision variables.
        variables: usize,
        /// Constraint rows.
        constraints: usize,
        /// The estimated seconds.
        seconds: f64,
    },
    /// The problem is infeasible on the whole region box.
    #[error("the problem is infeasible everywhere in the region box")]
    InfeasibleEverywhere,
    /// The feasible set has no interior in the region box (it is a point, a
    /// segment or another lower-dimensional set): no law has a region.
    #[error("the feasible set has no interior in the region box (it is lower-dimensional)")]
    NoInterior,
    /// A QP/LP backend failure or an ill-conditioned KKT system.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// Any error of the library, with its exit code.
#[derive(Debug, Error)]
pub enum Error {
    /// Bad spec (exit 2).
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A file that cannot be read or written, or a bad flag (exit 2).
    #[error("{file}: {message}")]
    Input {
        /// File or flag name.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The solver could not finish (exit 3).
    #[error("{file}: {source}")]
    Solve {
        /// The spec file.
        file: String,
        /// Why.
        source: SolveError,
    },
    /// Verification found a disagreement (exit 1).
    #[error("verification failed: {0}")]
    Verification(String),
    /// Emission failed (exit 3): a law the emitter cannot express.
    #[error("emit: {0}")]
    Emit(String),
    /// The closed-loop certificate ran and failed (exit 4, `verify
    /// --closed-loop`): the law's feasible set is not invariant.
    #[error("closed-loop certificate failed: {0}")]
    ClosedLoop(String),
    /// The closed-loop certificate could not be computed: a spec without
    /// dynamics or a law that does not fit it (exit 2), a vertex or time
    /// limit or a solver failure (exit 3).
    #[error("{file}: {source}")]
    Certify {
        /// The spec file.
        file: String,
        /// Why.
        source: crate::certify::CertifyError,
    },
}

impl Error {
    /// Process exit code for this error (`INTERFACES.md`).
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Verification(_) => 1,
            Error::Spec(_) | Error::Input { .. } => 2,
            Error::Solve { .. } | Error::Emit(_) => 3,
            Error::ClosedLoop(_) => 4,
            Error::Certify { source, .. } => match source {
                crate::certify::CertifyError::NoDynamics
                | crate::certify::CertifyError::Dimensions(_) => 2,
                crate::certify::CertifyError::VertexLimit { .. }
                | crate::certify::CertifyError::ThinRegion { .. }
                | crate::certify::CertifyError::Solve(_) => 3,
            },
        }
    }

    /// Shorthand for an [`Error::Input`].
    pub fn input(file: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Input {
            file: file.into(),
            message: message.into(),
        }
    }
}
