//! Reading and validating a controller spec (`SPEC-FORMAT.md`, version 1).
//!
//! The JSON is walked by hand (from a `serde_json::Value`) rather than
//! deserialised with derive, so that every error names the JSON path of the
//! offending key (`weights.r`, `model.discrete.a[1][0]`), unknown and
//! repeated keys are rejected with their path, and nothing is silently
//! defaulted.
//!
//! Every number and size is bounded ([`MAX_MAGNITUDE`], [`MAX_STATES`], …)
//! so that the numerical work done on a spec before the solver (the
//! zero-order hold, the stabilisability test, the Riccati equation, the
//! eigenvalue checks of the weights) can neither overflow nor run without
//! end.
//!
//! Project extension (keeps every version-1 spec valid): an optional
//! top-level `"controller": "mpc" | "dlqr"` (default `"mpc"`). A `"dlqr"`
//! spec gives `model`, `weights.q`, `weights.r`, `region` and `codegen`, and
//! no `horizon`, `constraints` or `weights.terminal`: the law is the
//! unconstrained infinite-horizon LQR `u = -K x` over the whole region box.

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use sha2::{Digest, Sha256};

use crate::error::SpecError;
use crate::geometry::Bounds;
use crate::mpqp::Mpqp;
use crate::tree::{TreeMethod, VERTEX_TREE_MAX_DIM};

/// Longest horizon accepted. The condensed QP has `N · m` variables and up to
/// `2N(m + n)` constraints; beyond 100 steps an explicit solution is far out of
/// reach (region counts grow combinatorially), so a larger value is a typo.
pub const MAX_HORIZON: usize = 100;

/// Largest magnitude of a number in a spec (matrix and weight entries,
/// bounds, `v_ref`, `w_ref`, `ts`), and of an entry of the discretised
/// model. A well-posed control problem in any sensible units is many
/// orders below it, and it keeps the products formed before the solver
/// (`[A − λI, B]` times its adjoint, `AᵀPA` in the Riccati iteration, the
/// Padé terms of the matrix exponential) below ~1e50, far from the
/// overflow (1e308) that turns nalgebra's iterative decompositions into
/// NaN loops or panics.
pub const MAX_MAGNITUDE: f64 = 1e12;

/// Most states (parameters of a raw mpQP). Explicit solutions are out of
/// reach long before (region counts grow combinatorially with the state
/// dimension); the bound keeps the load-time checks (a Schur and an SVD
/// per unstable eigenvalue in the stabilisability test: O(n⁴)) well below
/// a second.
pub const MAX_STATES: usize = 64;

/// Most inputs of a model spec, for the same reason as [`MAX_STATES`].
pub const MAX_INPUTS: usize = 64;

/// Most decision variables of a raw mpQP: `mpqp.h` is checked positive
/// definite by a symmetric eigen-decomposition at load time, O(n_z³),
/// about a second at 1000.
pub const MAX_MPQP_VARIABLES: usize = 1000;

/// Most constraint rows of a raw mpQP: as many as the largest condensed
/// MPC problem has, `2 · MAX_HORIZON · (MAX_STATES + MAX_INPUTS)`.
pub const MAX_MPQP_CONSTRAINTS: usize = 2 * MAX_HORIZON * (MAX_STATES + MAX_INPUTS);

/// Most matrix entries the condensing of a model spec may hold
/// ([`condensed_entries`]): 2^27 entries are 1 GiB of `f64`, orders of
/// magnitude more than any problem with an explicit solution needs, while
/// 64 states and 64 inputs over 100 steps would need 1.6 · 10⁸ and run the
/// machine out of memory before the solver starts.
pub const MAX_CONDENSED_ENTRIES: u64 = 1 << 27;

/// The entries of the largest matrices that condensing an MPC problem of
/// horizon `horizon`, `n` states, `m` inputs and `rows` constraint rows
/// holds at once: H (`(N·m)²`), G (`rows × N·m`, built as rows and then
/// copied), the prediction matrix Γ and ΓᵀQ̄ (`2 · N·n × N·m`) and the
/// block-diagonal state weight Q̄ (`(N·n)²`).
pub fn condensed_entries(horizon: usize, n: usize, m: usize, rows: usize) -> u64 {
    let (nz, nx, rows) = (
        (horizon as u64).saturating_mul(m as u64),
        (horizon as u64).saturating_mul(n as u64),
        rows as u64,
    );
    nz.saturating_mul(nz)
        .saturating_add(rows.saturating_mul(nz).saturating_mul(2))
        .saturating_add(nx.saturating_mul(nx))
        .saturating_add(nx.saturating_mul(nz).saturating_mul(2))
}

/// Longest spec `name`. `NAME.law.json` with its temporary suffix
/// (`.NAME.law.json.PID-COUNTER-RANDOM.tmp`, about 50 more bytes) stays far
/// below the 255-byte file-name limit of common file systems, so a name
/// that passes validation can always be written.
pub const MAX_NAME_LEN: usize = 64;

/// Names that cannot be a module of the generated crate: every Rust
/// keyword (strict, reserved and the edition-dependent ones), and `lib`
/// (`lib.rs` is the crate root).
pub const RESERVED_NAMES: &[&str] = &[
    "abstract", "as", "async", "await", "become", "box", "break", "const", "continue", "crate",
    "do", "dyn", "else", "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl",
    "in", "let", "lib", "loop", "macro", "match", "mod", "move", "mut", "override", "priv", "pub",
    "ref", "return", "self", "static", "struct", "super", "trait", "true", "try", "type", "typeof",
    "union", "unsafe", "unsized", "use", "virtual", "where", "while", "yield",
];

/// Iterations an eigenvalue decomposition may take per matrix dimension
/// (at least 10 dimensions' worth) before it counts as not converging.
/// LAPACK allows 30 per dimension; nalgebra's QR iteration has no
/// exceptional shifts, so it gets more room. Without a cap a matrix with a
/// NaN (or on the edge of overflow) makes nalgebra iterate forever.
pub const EIG_ITER_PER_DIM: usize = 100;

/// The iteration cap of an eigenvalue decomposition of an `n × n` matrix
/// ([`EIG_ITER_PER_DIM`]).
pub fn eig_max_iter(n: usize) -> usize {
    EIG_ITER_PER_DIM * n.max(10)
}

/// Symmetry is tested as `|M - Mᵀ|_max <= SYMMETRY_TOL · max(1, |M|_max)`:
/// matrices typed in JSON are symmetric to the digit, so anything above
/// round-off of a decimal literal is a mistake.
pub const SYMMETRY_TOL: f64 = 1e-9;

/// An eigenvalue of Q (or P) below `-PSD_TOL · max(1, |Q|_max)` makes it not
/// positive semidefinite: the eigen-solver's round-off is ~1e-15 relative.
pub const PSD_TOL: f64 = 1e-10;

/// R must have every eigenvalue above `PD_TOL · max(1, |R|_max)`: below that
/// the condensed Hessian is numerically singular.
pub const PD_TOL: f64 = 1e-10;

/// Scalar type of the emitted tables and routine (`codegen.float`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FloatKind {
    /// `f32`.
    F32,
    /// `f64`.
    F64,
}

/// Which controller a spec asks for (`controller`), and its law implements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Explicit MPC: the partition of the mpQP.
    Mpc,
    /// Discrete LQR `u = -K x`, one region covering the box.
    Dlqr,
}

/// The dynamics of an MPC spec.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelSpec {
    /// `x⁺ = A x + B u`.
    Discrete {
        /// A (n×n).
        a: DMatrix<f64>,
        /// B (n×m).
        b: DMatrix<f64>,
    },
    /// `ẋ = A x + B u`, zero-order hold over `ts`.
    Continuous {
        /// A (n×n).
        a: DMatrix<f64>,
        /// B (n×m).
        b: DMatrix<f64>,
        /// Sampling time in seconds.
        ts: f64,
    },
    /// The unicycle target-tracking error model, linearised at zero error.
    UnicycleError {
        /// Target linear speed (m/s).
        v_ref: f64,
        /// Target angular speed (rad/s).
        w_ref: f64,
        /// Sampling time in seconds.
        ts: f64,
    },
}

/// Terminal weight choice.
#[derive(Debug, Clone, PartialEq)]
pub enum Terminal {
    /// Stabilising DARE solution.
    Lqr,
    /// P = Q.
    Q,
    /// A given matrix.
    Matrix(DMatrix<f64>),
}

/// A bound vector whose entries may be absent (`null`: unbounded).
pub type OptionalBounds = Vec<Option<f64>>;

/// The MPC problem of a spec with a model.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSpec {
    /// Dynamics.
    pub model: ModelSpec,
    /// Horizon N (0 for a DLQR spec, which has none).
    pub horizon: usize,
    /// State weight Q (n×n).
    pub q: DMatrix<f64>,
    /// Input weight R (m×m).
    pub r: DMatrix<f64>,
    /// Terminal weight.
    pub terminal: Terminal,
    /// Input bounds, length m each.
    pub u_min: OptionalBounds,
    /// Input upper bounds.
    pub u_max: OptionalBounds,
    /// State bounds (k = 1 … N), length n each.
    pub x_min: OptionalBounds,
    /// State upper bounds.
    pub x_max: OptionalBounds,
    /// Control horizon N_c ≤ N (`control_horizon`, default N): the inputs
    /// u_0 … u_{N_c−1} are free and u_k = u_{N_c−1} for k ≥ N_c.
    pub control_horizon: usize,
    /// The weighted output (`output`); none: the cost weighs the state.
    pub output: Option<Output>,
    /// Weight on Δu_k = u_k − u_{k−1} (`weights.r_delta`, m×m), with
    /// u_{−1} the previous input, a parameter of the law.
    pub r_delta: Option<DMatrix<f64>>,
    /// Rate bounds on Δu_k, k = 0 … N−1 (`constraints.du_min`), length m
    /// (all `None` when absent).
    pub du_min: OptionalBounds,
    /// Upper rate bounds (`constraints.du_max`).
    pub du_max: OptionalBounds,
    /// Mixed constraints `min ≤ A_x x_k + A_u u_k ≤ max`, k = 0 … N−1
    /// (`constraints.mixed`).
    pub mixed: Option<Mixed>,
    /// Softened constraints (`constraints.soft`).
    pub soft: Option<Soft>,
    /// Terminal constraint on x_N (`terminal_set`).
    pub terminal_set: Option<TerminalSet>,
}

/// The output a tracking cost weighs (`output`): `y_k = C x_k`, and the
/// cost is on `y_k − r` when `reference` is set.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// C (p×n; `output.c`, default I).
    pub c: DMatrix<f64>,
    /// Whether the reference r (p) is a parameter of the law
    /// (`output.reference`).
    pub reference: bool,
}

/// Rows `min ≤ A_x x_k + A_u u_k ≤ max` (`constraints.mixed`).
#[derive(Debug, Clone, PartialEq)]
pub struct Mixed {
    /// A_x (rows×n).
    pub a_x: DMatrix<f64>,
    /// A_u (rows×m).
    pub a_u: DMatrix<f64>,
    /// Lower bounds (`None`: unbounded).
    pub min: OptionalBounds,
    /// Upper bounds.
    pub max: OptionalBounds,
}

/// Which constraints hold softly, through one slack ε ≥ 0 added to every
/// softened row (`g(x, u) ≤ b + ε`), and its penalty `linear · ε +
/// quadratic · ε²` in the cost (`constraints.soft`).
#[derive(Debug, Clone, PartialEq)]
pub struct Soft {
    /// The state bounds are soft (`constraints.soft.states`).
    pub states: bool,
    /// The mixed rows are soft (`constraints.soft.mixed`).
    pub mixed: bool,
    /// Linear penalty weight ρ₁ ≥ 0: the exact-penalty term.
    pub linear: f64,
    /// Quadratic penalty weight ρ₂ > 0 (keeps the QP strictly convex).
    pub quadratic: f64,
}

/// A terminal constraint set (`terminal_set`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TerminalSet {
    /// `"lqr_admissible"`: the maximal output-admissible set of the LQR
    /// closed loop `x⁺ = (A − B K) x` under the state, input and mixed
    /// constraints.
    LqrAdmissible,
}

/// Where each part of the law's parameter vector θ starts: the state x
/// (always first), then the previous input u_{−1} (when a Δu weight or
/// rate bound makes it a parameter), then the reference r.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameters {
    /// States n.
    pub states: usize,
    /// Previous-input entries (0 or m).
    pub previous_input: usize,
    /// Reference entries (0 or p).
    pub reference: usize,
}

impl Parameters {
    /// n_θ.
    pub fn len(&self) -> usize {
        self.states + self.previous_input + self.reference
    }

    /// Whether θ is empty (never, for a valid spec).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether θ is the state alone.
    pub fn is_state_only(&self) -> bool {
        self.previous_input == 0 && self.reference == 0
    }

    /// The range of θ holding the previous input.
    pub fn previous_input_range(&self) -> std::ops::Range<usize> {
        self.states..self.states + self.previous_input
    }

    /// The range of θ holding the reference.
    pub fn reference_range(&self) -> std::ops::Range<usize> {
        let start = self.states + self.previous_input;
        start..start + self.reference
    }
}

impl MpcSpec {
    /// Inputs m.
    pub fn n_u(&self) -> usize {
        self.r.nrows()
    }

    /// Whether the previous input is a parameter (a Δu weight or bound).
    pub fn uses_previous_input(&self) -> bool {
        self.r_delta.is_some()
            || self
                .du_min
                .iter()
                .chain(self.du_max.iter())
                .any(Option::is_some)
    }

    /// The weight on the state that the output weight means, `CᵀQC` (Q
    /// without an output): the LQR's state weight.
    pub fn state_weight(&self) -> std::borrow::Cow<'_, DMatrix<f64>> {
        match &self.output {
            Some(o) => std::borrow::Cow::Owned(o.c.transpose() * &self.q * &o.c),
            None => std::borrow::Cow::Borrowed(&self.q),
        }
    }

    /// States n of the model.
    pub fn n_x(&self) -> usize {
        match &self.model {
            ModelSpec::Discrete { a, .. } | ModelSpec::Continuous { a, .. } => a.nrows(),
            ModelSpec::UnicycleError { .. } => 3,
        }
    }

    /// The layout of the law's parameter vector.
    pub fn parameters(&self) -> Parameters {
        Parameters {
            states: self.n_x(),
            previous_input: if self.uses_previous_input() {
                self.n_u()
            } else {
                0
            },
            reference: match &self.output {
                Some(o) if o.reference => o.c.nrows(),
                _ => 0,
            },
        }
    }
}

/// What a spec asks to solve.
// One value per spec: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Formulation {
    /// An MPC problem with a model.
    Mpc(MpcSpec),
    /// A raw mpQP (`mpqp` key), over the spec's region box.
    Mpqp(Mpqp),
}

impl Formulation {
    /// The layout of the law's parameter vector (a raw mpQP's parameters
    /// all count as states).
    pub fn parameters(&self) -> Parameters {
        match self {
            Formulation::Mpc(m) => m.parameters(),
            Formulation::Mpqp(r) => Parameters {
                states: r.f.ncols(),
                previous_input: 0,
                reference: 0,
            },
        }
    }
}

/// A validated spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The file it was read from (as given).
    pub file: String,
    /// SHA-256 of the file bytes, lowercase hex.
    pub hash: String,
    /// Module name.
    pub name: String,
    /// Explicit MPC or DLQR.
    pub controller: ControllerKind,
    /// What it asks to solve.
    pub formulation: Formulation,
    /// The region box of θ (`region`).
    pub region: Bounds,
    /// Scalar type of the emitted code.
    pub float: FloatKind,
    /// The tree construction (`codegen.tree`; default: chosen by the tool).
    pub tree: TreeMethod,
    /// Bytes the emitted tables may grow to with a grid in front of the
    /// tree (`codegen.table_bytes`); `None`: the region table's bytes.
    pub table_bytes: Option<usize>,
    /// Multiple of the classified tree's default work budget
    /// (`codegen.tree_effort`, 1 to [`MAX_TREE_EFFORT`]; 1 by default).
    pub tree_effort: usize,
}

impl Spec {
    /// Parameter dimension n_θ: the states, then the previous input and
    /// the reference where the spec makes them parameters ([`Parameters`]).
    pub fn n_x(&self) -> usize {
        self.region.lo.len()
    }

    /// The layout of the law's parameter vector (a raw mpQP's parameters
    /// all count as states).
    pub fn parameters(&self) -> Parameters {
        self.formulation.parameters()
    }

    /// Input (output) dimension: the model's inputs, or the raw mpQP's
    /// `outputs`.
    pub fn n_u(&self) -> usize {
        match &self.formulation {
            Formulation::Mpc(m) => m.n_u(),
            Formulation::Mpqp(r) => r.n_out,
        }
    }

    /// A [`SpecError`] for this spec's file.
    pub fn error(&self, path: &str, message: impl Into<String>) -> SpecError {
        SpecError {
            file: self.file.clone(),
            path: path.to_string(),
            message: message.into(),
        }
    }
}

/// Reads and validates the spec at `path` (a regular file of at most
/// [`crate::input::MAX_SPEC_BYTES`]).
pub fn load(path: &Path) -> Result<Spec, SpecError> {
    let file = path.display().to_string();
    let bytes =
        crate::input::read_regular(path, crate::input::MAX_SPEC_BYTES, "a spec").map_err(|e| {
            SpecError {
                file: file.clone(),
                path: "(file)".into(),
                message: e.to_string(),
            }
        })?;
    parse(&file, &bytes)
}

/// Reads and validates the specs of one command (`mpcgen build`): no two
/// may have the same name, since they would write the same files.
pub fn load_unique(paths: &[std::path::PathBuf]) -> Result<Vec<Spec>, SpecError> {
    let mut specs: Vec<Spec> = Vec::with_capacity(paths.len());
    for path in paths {
        let spec = load(path)?;
        if let Some(first) = specs.iter().find(|s| s.name == spec.name) {
            return Err(spec.error(
                "name",
                format!(
                    "`{}` is also the name of {}: both would write {}.rs and {}.law.json",
                    spec.name, first.file, spec.name, spec.name
                ),
            ));
        }
        specs.push(spec);
    }
    Ok(specs)
}

/// Why `name` cannot be a spec's `name` (`None` when it can): the one rule
/// for every command, since it names the generated module and its files.
pub fn name_problem(name: &str) -> Option<String> {
    let mut chars = name.chars();
    let identifier = matches!(chars.next(), Some('a'..='z'))
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if !identifier {
        Some(format!("{name:?} is not an identifier [a-z][a-z0-9_]*"))
    } else if name.len() > MAX_NAME_LEN {
        Some(format!(
            "is {} characters long (at most {MAX_NAME_LEN}: it names the generated files)",
            name.len()
        ))
    } else if RESERVED_NAMES.contains(&name) {
        Some(format!(
            "`{name}` cannot be a module of the generated crate (a Rust keyword, or `lib`)"
        ))
    } else {
        None
    }
}

/// Parses and validates spec bytes; `file` names them in errors.
pub fn parse(file: &str, bytes: &[u8]) -> Result<Spec, SpecError> {
    let cx = Cx { file };
    let value: Value = crate::json::parse_strict(bytes).map_err(|e| match e {
        crate::json::StrictJsonError::DuplicateKey { ref path, .. } => cx.err(path, e.to_string()),
        crate::json::StrictJsonError::Malformed(_) => cx.err("(root)", e.to_string()),
    })?;
    let hash = hex(&Sha256::digest(bytes));
    let root = cx.object(&value, "(root)")?;
    let has_mpqp = root.contains_key("mpqp");
    let controller = match root.get("controller") {
        None => ControllerKind::Mpc,
        Some(v) => match v.as_str() {
            Some("mpc") => ControllerKind::Mpc,
            Some("dlqr") => ControllerKind::Dlqr,
            _ => return Err(cx.err("controller", "must be \"mpc\" or \"dlqr\"")),
        },
    };
    let allowed: &[&str] = match (has_mpqp, controller) {
        (true, _) => &["format", "name", "controller", "mpqp", "region", "codegen"],
        (false, ControllerKind::Mpc) => &[
            "format",
            "name",
            "controller",
            "model",
            "horizon",
            "control_horizon",
            "output",
            "weights",
            "constraints",
            "terminal_set",
            "region",
            "codegen",
        ],
        (false, ControllerKind::Dlqr) => &[
            "format",
            "name",
            "controller",
            "model",
            "weights",
            "region",
            "codegen",
        ],
    };
    cx.keys(root, "", allowed)?;
    if has_mpqp && controller == ControllerKind::Dlqr {
        return Err(cx.err("controller", "\"dlqr\" needs a model, not a raw mpqp"));
    }
    match root.get("format").and_then(Value::as_u64) {
        Some(1) => {}
        Some(_) => return Err(cx.err("format", "unsupported format version (only 1)")),
        None => return Err(cx.err("format", "required: the number 1")),
    }
    let name = match root.get("name").and_then(Value::as_str) {
        Some(n) => match name_problem(n) {
            None => n.to_string(),
            Some(why) => return Err(cx.err("name", why)),
        },
        None => return Err(cx.err("name", "required: a string [a-z][a-z0-9_]*")),
    };
    let mut formulation = if has_mpqp {
        Formulation::Mpqp(cx.raw_mpqp(root.get("mpqp").unwrap_or(&Value::Null))?)
    } else {
        Formulation::Mpc(cx.mpc(root, controller)?)
    };
    let region = cx.region(root.get("region"), formulation.parameters())?;
    if let Formulation::Mpqp(mp) = &mut formulation {
        mp.region.clone_from(&region);
    }
    let codegen = cx.codegen(root.get("codegen"), region.lo.len())?;
    Ok(Spec {
        file: file.to_string(),
        hash,
        name,
        controller,
        formulation,
        region,
        float: codegen.float,
        tree: codegen.tree,
        table_bytes: codegen.table_bytes,
        tree_effort: codegen.tree_effort,
    })
}

/// Largest `codegen.table_bytes`: the emitted tables are indexed by `u32`,
/// and a grid larger than this is more than any microcontroller's flash.
pub const MAX_TABLE_BYTES: u64 = 1 << 31;

/// Largest `codegen.tree_effort`: a hundred times the default budget is
/// minutes of tree for the largest partitions that build in seconds, and
/// a larger number is more likely a slip than a wish (the time limit
/// stops a build either way).
pub const MAX_TREE_EFFORT: u64 = 100;

/// The `codegen` object, validated.
struct Codegen {
    float: FloatKind,
    tree: TreeMethod,
    table_bytes: Option<usize>,
    tree_effort: usize,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Validation context: the file name for errors.
struct Cx<'a> {
    file: &'a str,
}

impl Cx<'_> {
    fn err(&self, path: &str, message: impl Into<String>) -> SpecError {
        SpecError {
            file: self.file.to_string(),
            path: if path.is_empty() {
                "(root)".into()
            } else {
                path.to_string()
            },
            message: message.into(),
        }
    }

    /// `codegen`: the float type, the tree construction and the table
    /// budget of the emitted module (`n` parameters).
    fn codegen(&self, v: Option<&Value>, n: usize) -> Result<Codegen, SpecError> {
        let mut out = Codegen {
            float: FloatKind::F32,
            tree: TreeMethod::Auto,
            table_bytes: None,
            tree_effort: 1,
        };
        let Some(v) = v else { return Ok(out) };
        let o = self.object(v, "codegen")?;
        self.keys(
            o,
            "codegen",
            &["float", "table_bytes", "tree", "tree_effort"],
        )?;
        if let Some(f) = o.get("float") {
            out.float = match f.as_str() {
                Some("f32") => FloatKind::F32,
                Some("f64") => FloatKind::F64,
                _ => return Err(self.err("codegen.float", "must be \"f32\" or \"f64\"")),
            };
        }
        if let Some(t) = o.get("tree") {
            out.tree = match t.as_str() {
                Some("auto") => TreeMethod::Auto,
                Some("vertex") if n <= VERTEX_TREE_MAX_DIM => TreeMethod::Vertex,
                Some("vertex") => {
                    return Err(self.err(
                        "codegen.tree",
                        format!(
                            "\"vertex\" is built for at most {VERTEX_TREE_MAX_DIM} parameters \
                             (this spec has {n}); use \"auto\" or \"classified\""
                        ),
                    ))
                }
                Some("classified") => TreeMethod::Classified,
                _ => {
                    return Err(self.err(
                        "codegen.tree",
                        "must be \"auto\", \"vertex\" or \"classified\"",
                    ))
                }
            };
        }
        if let Some(b) = o.get("table_bytes") {
            out.table_bytes = match b.as_u64() {
                Some(b) if b <= MAX_TABLE_BYTES => usize::try_from(b).ok(),
                _ => None,
            };
            if out.table_bytes.is_none() {
                return Err(self.err(
                    "codegen.table_bytes",
                    format!("must be an integer from 0 to {MAX_TABLE_BYTES}"),
                ));
            }
        }
        if let Some(e) = o.get("tree_effort") {
            out.tree_effort = match e.as_u64() {
                Some(e @ 1..=MAX_TREE_EFFORT) => usize::try_from(e).unwrap_or(1),
                _ => {
                    return Err(self.err(
                        "codegen.tree_effort",
                        format!("must be an integer from 1 to {MAX_TREE_EFFORT}"),
                    ))
                }
            };
        }
        Ok(out)
    }

    fn object<'v>(&self, v: &'v Value, path: &str) -> Result<&'v Map<String, Value>, SpecError> {
        v.as_object()
            .ok_or_else(|| self.err(path, "must be a JSON object"))
    }

    fn keys(&self, o: &Map<String, Value>, path: &str, allowed: &[&str]) -> Result<(), SpecError> {
        // Map iteration is sorted, so the first unknown key reported is stable.
        for k in o.keys() {
            if !allowed.contains(&k.as_str()) {
                let p = join(path, k);
                return Err(self.err(
                    &p,
                    format!("unknown key (allowed here: {})", allowed.join(", ")),
                ));
            }
        }
        Ok(())
    }

    fn number(&self, v: &Value, path: &str) -> Result<f64, SpecError> {
        match v.as_f64() {
            Some(x) if x.is_finite() && x.abs() <= MAX_MAGNITUDE => Ok(x),
            Some(x) if x.is_finite() => Err(self.err(
                path,
                format!("{x:e} is too large (magnitude at most {MAX_MAGNITUDE:e})"),
            )),
            _ => Err(self.err(path, "must be a finite number")),
        }
    }

    /// A dimension of at most `max`.
    fn dimension(&self, path: &str, what: &str, got: usize, max: usize) -> Result<(), SpecError> {
        if got > max {
            return Err(self.err(
                path,
                format!("{got} {what} is more than the {max} an explicit solution can have"),
            ));
        }
        Ok(())
    }

    fn positive(&self, v: Option<&Value>, path: &str) -> Result<f64, SpecError> {
        let v = v.ok_or_else(|| self.err(path, "required"))?;
        let x = self.number(v, path)?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.err(path, format!("must be positive (got {x})")))
        }
    }

    fn vector(&self, v: &Value, path: &str) -> Result<Vec<f64>, SpecError> {
        let arr = v
            .as_array()
            .ok_or_else(|| self.err(path, "must be an array of numbers"))?;
        arr.iter()
            .enumerate()
            .map(|(i, x)| self.number(x, &format!("{path}[{i}]")))
            .collect()
    }

    fn bounds(&self, v: &Value, path: &str, len: usize) -> Result<OptionalBounds, SpecError> {
        let arr = v
            .as_array()
            .ok_or_else(|| self.err(path, "must be an array of numbers or nulls"))?;
        if arr.len() != len {
            return Err(self.err(path, format!("must have {len} entries (got {})", arr.len())));
        }
        arr.iter()
            .enumerate()
            .map(|(i, x)| {
                if x.is_null() {
                    Ok(None)
                } else {
                    self.number(x, &format!("{path}[{i}]")).map(Some)
                }
            })
            .collect()
    }

    fn matrix(&self, v: &Value, path: &str) -> Result<DMatrix<f64>, SpecError> {
        let rows = v
            .as_array()
            .ok_or_else(|| self.err(path, "must be a matrix (array of rows)"))?;
        if rows.is_empty() {
            return Err(self.err(path, "must have at least one row"));
        }
        let mut data = Vec::new();
        let mut ncols = None;
        for (i, row) in rows.iter().enumerate() {
            let p = format!("{path}[{i}]");
            let r = self.vector(row, &p)?;
            match ncols {
                None if r.is_empty() => return Err(self.err(&p, "rows must not be empty")),
                None => ncols = Some(r.len()),
                Some(c) if c != r.len() => {
                    return Err(self.err(
                        &p,
                        format!("row has {} entries, the first row has {c}", r.len()),
                    ))
                }
                _ => {}
            }
            data.extend(r);
        }
        let ncols = ncols.unwrap_or(0);
        Ok(DMatrix::from_row_slice(rows.len(), ncols, &data))
    }

    fn shape(&self, m: &DMatrix<f64>, path: &str, r: usize, c: usize) -> Result<(), SpecError> {
        if m.nrows() != r || m.ncols() != c {
            return Err(self.err(
                path,
                format!("must be {r}×{c} (got {}×{})", m.nrows(), m.ncols()),
            ));
        }
        Ok(())
    }

    /// A weight: a diagonal vector or a full matrix, symmetric.
    fn weight(&self, v: &Value, path: &str, n: usize) -> Result<DMatrix<f64>, SpecError> {
        let is_matrix = v
            .as_array()
            .is_some_and(|a| a.first().is_some_and(Value::is_array));
        let m = if is_matrix {
            self.matrix(v, path)?
        } else {
            let d = self.vector(v, path)?;
            if d.len() != n {
                return Err(self.err(
                    path,
                    format!("diagonal must have {n} entries (got {})", d.len()),
                ));
            }
            DMatrix::from_diagonal(&DVector::from_vec(d))
        };
        self.shape(&m, path, n, n)?;
        self.symmetric(&m, path)?;
        Ok(m)
    }

    fn symmetric(&self, m: &DMatrix<f64>, path: &str) -> Result<(), SpecError> {
        let scale = m.amax().max(1.0);
        if (m - m.transpose()).amax() > SYMMETRY_TOL * scale {
            return Err(self.err(path, "must be symmetric"));
        }
        Ok(())
    }

    /// The smallest eigenvalue of the symmetric part of `m` (an iteration
    /// capped by [`eig_max_iter`]).
    fn min_eigenvalue(&self, m: &DMatrix<f64>, path: &str) -> Result<f64, SpecError> {
        let sym = (m + m.transpose()) * 0.5;
        let n = sym.nrows();
        nalgebra::SymmetricEigen::try_new(sym, f64::EPSILON, eig_max_iter(n))
            .map(|e| e.eigenvalues.min())
            .filter(|e| e.is_finite())
            .ok_or_else(|| {
                self.err(
                    path,
                    format!(
                        "its eigenvalues did not converge in {} iterations",
                        eig_max_iter(n)
                    ),
                )
            })
    }

    fn psd(&self, m: &DMatrix<f64>, path: &str) -> Result<(), SpecError> {
        let e = self.min_eigenvalue(m, path)?;
        if e < -PSD_TOL * m.amax().max(1.0) {
            return Err(self.err(
                path,
                format!("must be positive semidefinite (eigenvalue {e:.6})"),
            ));
        }
        Ok(())
    }

    fn pd(&self, m: &DMatrix<f64>, path: &str) -> Result<(), SpecError> {
        let e = self.min_eigenvalue(m, path)?;
        if e <= PD_TOL * m.amax().max(1.0) {
            return Err(self.err(
                path,
                format!("must be positive definite (eigenvalue {e:.6})"),
            ));
        }
        Ok(())
    }

    fn model(&self, v: Option<&Value>) -> Result<ModelSpec, SpecError> {
        let v = v.ok_or_else(|| self.err("model", "required (or give \"mpqp\")"))?;
        let o = self.object(v, "model")?;
        let forms = ["discrete", "continuous", "unicycle_error"];
        let given: Vec<&str> = forms
            .iter()
            .copied()
            .filter(|f| o.contains_key(*f))
            .collect();
        if given.len() != 1 {
            return Err(self.err(
                "model",
                "must give exactly one of \"discrete\", \"continuous\", \"unicycle_error\"",
            ));
        }
        let form = given[0];
        let allowed: &[&str] = if form == "discrete" {
            &["discrete"]
        } else {
            &[form, "ts"]
        };
        self.keys(o, "model", allowed)?;
        let inner_path = format!("model.{form}");
        let inner = self.object(&o[form], &inner_path)?;
        match form {
            "discrete" | "continuous" => {
                self.keys(inner, &inner_path, &["a", "b"])?;
                let pa = format!("{inner_path}.a");
                let pb = format!("{inner_path}.b");
                let a = self.matrix(inner.get("a").unwrap_or(&Value::Null), &pa)?;
                let b = self.matrix(inner.get("b").unwrap_or(&Value::Null), &pb)?;
                let n = a.nrows();
                self.dimension(&pa, "states", n, MAX_STATES)?;
                self.shape(&a, &pa, n, n)?;
                self.dimension(&pb, "inputs", b.ncols(), MAX_INPUTS)?;
                if b.nrows() != n {
                    return Err(self.err(
                        &pb,
                        format!("must have {n} rows like A (got {})", b.nrows()),
                    ));
                }
                if form == "discrete" {
                    Ok(ModelSpec::Discrete { a, b })
                } else {
                    let ts = self.positive(o.get("ts"), "model.ts")?;
                    Ok(ModelSpec::Continuous { a, b, ts })
                }
            }
            _ => {
                self.keys(inner, &inner_path, &["v_ref", "w_ref"])?;
                let v_ref = self.number(
                    inner
                        .get("v_ref")
                        .ok_or_else(|| self.err(&format!("{inner_path}.v_ref"), "required"))?,
                    &format!("{inner_path}.v_ref"),
                )?;
                let w_ref = self.number(
                    inner
                        .get("w_ref")
                        .ok_or_else(|| self.err(&format!("{inner_path}.w_ref"), "required"))?,
                    &format!("{inner_path}.w_ref"),
                )?;
                let ts = self.positive(o.get("ts"), "model.ts")?;
                Ok(ModelSpec::UnicycleError { v_ref, w_ref, ts })
            }
        }
    }

    fn mpc(
        &self,
        root: &Map<String, Value>,
        controller: ControllerKind,
    ) -> Result<MpcSpec, SpecError> {
        let model = self.model(root.get("model"))?;
        let (n, m) = match &model {
            ModelSpec::Discrete { a, b } | ModelSpec::Continuous { a, b, .. } => {
                (a.nrows(), b.ncols())
            }
            ModelSpec::UnicycleError { .. } => (3, 2),
        };
        let dlqr = controller == ControllerKind::Dlqr;
        let horizon = if dlqr {
            0
        } else {
            self.steps(root.get("horizon"), "horizon", MAX_HORIZON)?
        };
        let control_horizon = match root.get("control_horizon") {
            None => horizon,
            Some(v) => {
                let nc = self.steps(Some(v), "control_horizon", horizon)?;
                if nc > horizon {
                    return Err(self.err(
                        "control_horizon",
                        format!("must be at most the horizon {horizon} (got {nc})"),
                    ));
                }
                nc
            }
        };
        let output = match root.get("output") {
            None => None,
            Some(v) => Some(self.output(v, n)?),
        };
        let p = output.as_ref().map_or(n, |o| o.c.nrows());
        let reference = output.as_ref().is_some_and(|o| o.reference);

        let w = root
            .get("weights")
            .ok_or_else(|| self.err("weights", "required"))?;
        let wo = self.object(w, "weights")?;
        let allowed: &[&str] = if dlqr {
            &["q", "r"]
        } else {
            &["q", "r", "r_delta", "terminal"]
        };
        self.keys(wo, "weights", allowed)?;
        let q = self.weight(
            wo.get("q")
                .ok_or_else(|| self.err("weights.q", "required"))?,
            "weights.q",
            p,
        )?;
        self.psd(&q, "weights.q")?;
        let r = self.weight(
            wo.get("r")
                .ok_or_else(|| self.err("weights.r", "required"))?,
            "weights.r",
            m,
        )?;
        let r_delta = match wo.get("r_delta") {
            None => None,
            Some(v) => {
                let rd = self.weight(v, "weights.r_delta", m)?;
                self.psd(&rd, "weights.r_delta")?;
                Some(rd)
            }
        };
        // The condensed Hessian is positive definite when R is, or when the
        // Δu weight is: Δu is an invertible (lower block-triangular) map of
        // the inputs once the previous input is fixed.
        let r_pd = self.pd(&r, "weights.r");
        match (&r_pd, &r_delta) {
            (Ok(()), _) => {}
            (Err(_), Some(rd)) => {
                self.psd(&r, "weights.r")?;
                self.pd(rd, "weights.r_delta").map_err(|_| {
                    self.err(
                        "weights.r",
                        "weights.r or weights.r_delta must be positive definite (the QP \
                         must be strictly convex in the inputs)",
                    )
                })?;
            }
            (Err(e), None) => return Err(e.clone()),
        }
        let terminal = match wo.get("terminal") {
            Some(Value::String(s)) if s == "q" => Terminal::Q,
            None | Some(Value::String(_)) if reference => {
                return Err(self.err(
                    "weights.terminal",
                    "with output.reference, give \"q\" or a p×p matrix on y_N − r (\"lqr\", \
                     the default, weighs x_N and needs no reference)",
                ));
            }
            None => Terminal::Lqr,
            Some(Value::String(s)) if s == "lqr" => Terminal::Lqr,
            Some(v @ Value::Array(_)) => {
                let pm = self.matrix(v, "weights.terminal")?;
                self.shape(&pm, "weights.terminal", p, p)?;
                self.symmetric(&pm, "weights.terminal")?;
                self.psd(&pm, "weights.terminal")?;
                Terminal::Matrix(pm)
            }
            Some(_) => {
                return Err(self.err(
                    "weights.terminal",
                    "must be \"lqr\", \"q\" or a matrix (n×n, or p×p with an output)",
                ))
            }
        };
        if terminal == Terminal::Lqr && r_pd.is_err() {
            return Err(self.err(
                "weights.terminal",
                "\"lqr\" needs weights.r positive definite (the Riccati equation of A, B, Q, \
                 R); give \"q\" or a matrix",
            ));
        }

        let unbounded = |k: usize| vec![None; k];
        let (mut u_min, mut u_max, mut x_min, mut x_max) =
            (unbounded(m), unbounded(m), unbounded(n), unbounded(n));
        let (mut du_min, mut du_max) = (unbounded(m), unbounded(m));
        let (mut mixed, mut soft) = (None, None);
        if let Some(c) = root.get("constraints") {
            let co = self.object(c, "constraints")?;
            self.keys(
                co,
                "constraints",
                &[
                    "u_min", "u_max", "x_min", "x_max", "du_min", "du_max", "mixed", "soft",
                ],
            )?;
            for (key, len, dst) in [
                ("u_min", m, &mut u_min),
                ("u_max", m, &mut u_max),
                ("x_min", n, &mut x_min),
                ("x_max", n, &mut x_max),
                ("du_min", m, &mut du_min),
                ("du_max", m, &mut du_max),
            ] {
                if let Some(v) = co.get(key) {
                    *dst = self.bounds(v, &format!("constraints.{key}"), len)?;
                }
            }
            for (lo, hi, name) in [(&u_min, &u_max, "u"), (&x_min, &x_max, "x")] {
                self.ordered(lo, hi, &format!("constraints.{name}_min"))?;
            }
            // After the control horizon Δu = 0, so 0 must be a rate the
            // bounds allow.
            for (bounds, key, bad) in [(&du_min, "du_min", 1.0), (&du_max, "du_max", -1.0)] {
                if let Some(i) = bounds.iter().position(|b| b.is_some_and(|v| v * bad > 0.0)) {
                    return Err(self.err(
                        &format!("constraints.{key}[{i}]"),
                        "a rate bound must allow Δu = 0 (du_min ≤ 0 ≤ du_max)",
                    ));
                }
            }
            if let Some(v) = co.get("mixed") {
                mixed = Some(self.mixed(v, n, m)?);
            }
            if let Some(v) = co.get("soft") {
                soft = Some(self.soft(v, &x_min, &x_max, mixed.is_some())?);
            }
        }
        let terminal_set = match root.get("terminal_set") {
            None => None,
            Some(Value::String(s)) if s == "lqr_admissible" => {
                if reference
                    || r_delta.is_some()
                    || du_min.iter().chain(&du_max).any(Option::is_some)
                {
                    return Err(self.err(
                        "terminal_set",
                        "\"lqr_admissible\" is the LQR set of the regulator: it cannot be \
                         combined with output.reference, weights.r_delta or rate bounds",
                    ));
                }
                if r_pd.is_err() {
                    return Err(self.err(
                        "terminal_set",
                        "\"lqr_admissible\" needs weights.r positive definite (the LQR gain)",
                    ));
                }
                Some(TerminalSet::LqrAdmissible)
            }
            Some(_) => return Err(self.err("terminal_set", "must be \"lqr_admissible\"")),
        };
        // Rows of G per step: every bounded input and rate at k < N_c, every
        // bounded state at k = 1 … N, every mixed row at k < N.
        let bounded = |v: &OptionalBounds| v.iter().filter(|b| b.is_some()).count();
        let per_step = bounded(&u_min)
            + bounded(&u_max)
            + bounded(&x_min)
            + bounded(&x_max)
            + bounded(&du_min)
            + bounded(&du_max)
            + mixed
                .as_ref()
                .map_or(0, |mx: &Mixed| bounded(&mx.min) + bounded(&mx.max));
        let entries = condensed_entries(horizon, n.max(p), m, horizon.saturating_mul(per_step));
        if entries > MAX_CONDENSED_ENTRIES {
            return Err(self.err(
                "horizon",
                format!(
                    "the condensed problem would hold {entries} matrix entries, more than \
                     {MAX_CONDENSED_ENTRIES} (1 GiB): shorten the horizon, or use fewer states, \
                     inputs or bounds"
                ),
            ));
        }
        Ok(MpcSpec {
            model,
            horizon,
            q,
            r,
            terminal,
            u_min,
            u_max,
            x_min,
            x_max,
            control_horizon,
            output,
            r_delta,
            du_min,
            du_max,
            mixed,
            soft,
            terminal_set,
        })
    }

    /// A step count (`horizon`, `control_horizon`): an integer in 1..=`max`.
    fn steps(&self, v: Option<&Value>, path: &str, max: usize) -> Result<usize, SpecError> {
        let h = v.ok_or_else(|| self.err(path, "required: an integer N >= 1"))?;
        match h.as_u64() {
            Some(0) => Err(self.err(path, "must be at least 1 (got 0)")),
            Some(k) if k as usize > MAX_HORIZON => Err(self.err(
                path,
                format!("{k} is absurd for an explicit solution (at most {MAX_HORIZON})"),
            )),
            Some(k) if k as usize > max => {
                Err(self.err(path, format!("must be at most the horizon {max} (got {k})")))
            }
            Some(k) => Ok(k as usize),
            None => Err(self.err(path, "must be an integer N >= 1")),
        }
    }

    /// Lower bounds not above their upper bounds; `path` names the lower.
    fn ordered(
        &self,
        lo: &OptionalBounds,
        hi: &OptionalBounds,
        path: &str,
    ) -> Result<(), SpecError> {
        for (i, (l, h)) in lo.iter().zip(hi.iter()).enumerate() {
            if let (Some(l), Some(h)) = (l, h) {
                if l > h {
                    return Err(self.err(
                        &format!("{path}[{i}]"),
                        format!("lower bound {l} exceeds upper bound {h}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// `output`: `{"c": C (p×n, default I), "reference": bool (default false)}`.
    fn output(&self, v: &Value, n: usize) -> Result<Output, SpecError> {
        let o = self.object(v, "output")?;
        self.keys(o, "output", &["c", "reference"])?;
        let c = match o.get("c") {
            None => DMatrix::identity(n, n),
            Some(v) => {
                let c = self.matrix(v, "output.c")?;
                self.dimension("output.c", "outputs", c.nrows(), MAX_STATES)?;
                if c.ncols() != n {
                    return Err(self.err(
                        "output.c",
                        format!("must have {n} columns like A (got {})", c.ncols()),
                    ));
                }
                c
            }
        };
        let reference = match o.get("reference") {
            None => false,
            Some(Value::Bool(b)) => *b,
            Some(_) => return Err(self.err("output.reference", "must be true or false")),
        };
        Ok(Output { c, reference })
    }

    /// `constraints.mixed`: `{"a_x": rows×n, "a_u": rows×m, "min": [...],
    /// "max": [...]}`, `min` and `max` optional (not both absent), `null`
    /// entries unbounded.
    fn mixed(&self, v: &Value, n: usize, m: usize) -> Result<Mixed, SpecError> {
        let path = "constraints.mixed";
        let o = self.object(v, path)?;
        self.keys(o, path, &["a_x", "a_u", "min", "max"])?;
        let get = |k: &str| {
            o.get(k)
                .ok_or_else(|| self.err(&format!("{path}.{k}"), "required"))
        };
        let a_x = self.matrix(get("a_x")?, &format!("{path}.a_x"))?;
        let rows = a_x.nrows();
        self.dimension(
            &format!("{path}.a_x"),
            "rows",
            rows,
            MAX_STATES + MAX_INPUTS,
        )?;
        self.shape(&a_x, &format!("{path}.a_x"), rows, n)?;
        let a_u = self.matrix(get("a_u")?, &format!("{path}.a_u"))?;
        self.shape(&a_u, &format!("{path}.a_u"), rows, m)?;
        if !o.contains_key("min") && !o.contains_key("max") {
            return Err(self.err(path, "give min, max or both"));
        }
        let side = |k: &str| match o.get(k) {
            None => Ok(vec![None; rows]),
            Some(v) => self.bounds(v, &format!("{path}.{k}"), rows),
        };
        let (min, max) = (side("min")?, side("max")?);
        self.ordered(&min, &max, &format!("{path}.min"))?;
        Ok(Mixed { a_x, a_u, min, max })
    }

    /// `constraints.soft`: `{"states": bool, "mixed": bool, "linear": ρ₁ ≥ 0,
    /// "quadratic": ρ₂ > 0}`; what it softens must exist.
    fn soft(
        &self,
        v: &Value,
        x_min: &OptionalBounds,
        x_max: &OptionalBounds,
        has_mixed: bool,
    ) -> Result<Soft, SpecError> {
        let path = "constraints.soft";
        let o = self.object(v, path)?;
        self.keys(o, path, &["states", "mixed", "linear", "quadratic"])?;
        let flag = |k: &str| match o.get(k) {
            None => Ok(false),
            Some(Value::Bool(b)) => Ok(*b),
            Some(_) => Err(self.err(&format!("{path}.{k}"), "must be true or false")),
        };
        let (states, mixed) = (flag("states")?, flag("mixed")?);
        if states && !x_min.iter().chain(x_max).any(Option::is_some) {
            return Err(self.err(
                &format!("{path}.states"),
                "there are no state bounds to soften",
            ));
        }
        if mixed && !has_mixed {
            return Err(self.err(
                &format!("{path}.mixed"),
                "there is no constraints.mixed to soften",
            ));
        }
        if !states && !mixed {
            return Err(self.err(path, "softens nothing: set states or mixed to true"));
        }
        let linear = {
            let p = format!("{path}.linear");
            let x = self.number(o.get("linear").ok_or_else(|| self.err(&p, "required"))?, &p)?;
            if x < 0.0 {
                return Err(self.err(&p, format!("must be at least 0 (got {x})")));
            }
            x
        };
        let quadratic = self.positive(o.get("quadratic"), &format!("{path}.quadratic"))?;
        Ok(Soft {
            states,
            mixed,
            linear,
            quadratic,
        })
    }

    /// The `mpqp` key, its parameter box left empty: it is the spec's
    /// region, read after it.
    fn raw_mpqp(&self, v: &Value) -> Result<Mpqp, SpecError> {
        let o = self.object(v, "mpqp")?;
        self.keys(o, "mpqp", &["h", "f", "c", "g", "w", "s", "outputs"])?;
        let get = |k: &str| {
            o.get(k)
                .ok_or_else(|| self.err(&format!("mpqp.{k}"), "required"))
        };
        let h = self.matrix(get("h")?, "mpqp.h")?;
        let nz = h.nrows();
        self.dimension("mpqp.h", "variables", nz, MAX_MPQP_VARIABLES)?;
        self.shape(&h, "mpqp.h", nz, nz)?;
        self.symmetric(&h, "mpqp.h")?;
        self.pd(&h, "mpqp.h")?;
        let f = self.matrix(get("f")?, "mpqp.f")?;
        if f.nrows() != nz {
            return Err(self.err("mpqp.f", format!("must have {nz} rows like H")));
        }
        let nt = f.ncols();
        self.dimension("mpqp.f", "parameters", nt, MAX_STATES)?;
        let c = match o.get("c") {
            None => DVector::zeros(nz),
            Some(v) => {
                let c = self.vector(v, "mpqp.c")?;
                if c.len() != nz {
                    return Err(self.err("mpqp.c", format!("must have {nz} entries")));
                }
                DVector::from_vec(c)
            }
        };
        let g = self.matrix(get("g")?, "mpqp.g")?;
        if g.ncols() != nz {
            return Err(self.err("mpqp.g", format!("must have {nz} columns like H")));
        }
        let mc = g.nrows();
        self.dimension("mpqp.g", "constraints", mc, MAX_MPQP_CONSTRAINTS)?;
        let w = self.vector(get("w")?, "mpqp.w")?;
        if w.len() != mc {
            return Err(self.err("mpqp.w", format!("must have {mc} entries like G's rows")));
        }
        let s = self.matrix(get("s")?, "mpqp.s")?;
        self.shape(&s, "mpqp.s", mc, nt)?;
        let outputs = match o.get("outputs") {
            None => nz,
            Some(v) => match v.as_u64() {
                Some(k) if k >= 1 && k as usize <= nz => k as usize,
                _ => return Err(self.err("mpqp.outputs", format!("must be in 1..={nz}"))),
            },
        };
        Ok(Mpqp {
            h,
            f,
            c,
            g,
            w: DVector::from_vec(w),
            s,
            n_out: outputs,
            region: Bounds {
                lo: Vec::new(),
                hi: Vec::new(),
            },
        })
    }

    /// The region box of θ: `x_min`/`x_max` for the states, then
    /// `u_prev_min`/`u_prev_max` and `r_min`/`r_max` where the layout has
    /// a previous input and a reference (and only there).
    fn region(&self, v: Option<&Value>, layout: Parameters) -> Result<Bounds, SpecError> {
        let v =
            v.ok_or_else(|| self.err("region", "required: {\"x_min\": [...], \"x_max\": [...]}"))?;
        let o = self.object(v, "region")?;
        let parts = [
            ("x", layout.states),
            ("u_prev", layout.previous_input),
            ("r", layout.reference),
        ];
        let allowed: Vec<String> = parts
            .iter()
            .filter(|(_, len)| *len > 0)
            .flat_map(|(k, _)| [format!("{k}_min"), format!("{k}_max")])
            .collect();
        let allowed: Vec<&str> = allowed.iter().map(String::as_str).collect();
        self.keys(o, "region", &allowed)?;
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for (part, len) in parts.into_iter().filter(|(_, len)| *len > 0) {
            let (l, h) = self.region_part(o, part, len)?;
            lo.extend(l);
            hi.extend(h);
        }
        Ok(Bounds { lo, hi })
    }

    /// `region.{part}_min` and `region.{part}_max`, each `len` finite
    /// numbers, the box's sides wide enough.
    fn region_part(
        &self,
        o: &Map<String, Value>,
        part: &str,
        len: usize,
    ) -> Result<(Vec<f64>, Vec<f64>), SpecError> {
        let mut out = Vec::new();
        for key in [format!("{part}_min"), format!("{part}_max")] {
            let p = format!("region.{key}");
            let x = self.vector(o.get(&key).ok_or_else(|| self.err(&p, "required"))?, &p)?;
            if x.len() != len {
                return Err(self.err(&p, format!("must have {len} entries (got {})", x.len())));
            }
            let bound = crate::ir::MAX_BOX_MAGNITUDE;
            if let Some(i) = x.iter().position(|v| v.abs() > bound) {
                return Err(self.err(
                    &format!("{p}[{i}]"),
                    format!(
                        "{:e} is too large for the region box (magnitude at most {bound:e})",
                        x[i]
                    ),
                ));
            }
            out.push(x);
        }
        let hi = out.pop().unwrap_or_default();
        let lo = out.pop().unwrap_or_default();
        for i in 0..len {
            if lo[i] >= hi[i] {
                return Err(self.err(
                    &format!("region.{part}_min[{i}]"),
                    format!(
                        "must be below region.{part}_max[{i}] ({} >= {})",
                        lo[i], hi[i]
                    ),
                ));
            }
            if !crate::ir::box_side_ok(lo[i], hi[i]) {
                return Err(self.err(
                    &format!("region.{part}_min[{i}]"),
                    format!(
                        "the side [{}, {}] is too narrow (at least {:e} of its magnitude)",
                        lo[i],
                        hi[i],
                        crate::ir::MIN_BOX_WIDTH_REL
                    ),
                ));
            }
        }
        Ok((lo, hi))
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}
