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
use crate::mpqp::Mpqp;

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
pub type Bounds = Vec<Option<f64>>;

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
    pub u_min: Bounds,
    /// Input upper bounds.
    pub u_max: Bounds,
    /// State bounds (k = 1 … N), length n each.
    pub x_min: Bounds,
    /// State upper bounds.
    pub x_max: Bounds,
}

/// What a spec asks to solve.
#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    /// An MPC problem with a model.
    Mpc(MpcSpec),
    /// A raw mpQP (`mpqp` key), over the spec's region box.
    Mpqp(Mpqp),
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
    /// The problem.
    pub problem: Problem,
    /// Region box lower corner.
    pub region_min: Vec<f64>,
    /// Region box upper corner.
    pub region_max: Vec<f64>,
    /// Scalar type of the emitted code.
    pub float: FloatKind,
}

impl Spec {
    /// State (parameter) dimension.
    pub fn n_x(&self) -> usize {
        self.region_min.len()
    }

    /// Input (output) dimension: the model's inputs, or the raw mpQP's
    /// `outputs`.
    pub fn n_u(&self) -> usize {
        match &self.problem {
            Problem::Mpc(m) => m.r.nrows(),
            Problem::Mpqp(r) => r.n_out,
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
            "weights",
            "constraints",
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
    let mut problem = if has_mpqp {
        Problem::Mpqp(cx.raw_mpqp(root.get("mpqp").unwrap_or(&Value::Null))?)
    } else {
        Problem::Mpc(cx.mpc(root, controller)?)
    };
    let n_x = match &problem {
        Problem::Mpc(m) => m.q.nrows(),
        Problem::Mpqp(r) => r.f.ncols(),
    };
    let (region_min, region_max) = cx.region(root.get("region"), n_x)?;
    if let Problem::Mpqp(mp) = &mut problem {
        mp.theta_min.clone_from(&region_min);
        mp.theta_max.clone_from(&region_max);
    }
    let float = match root.get("codegen") {
        None => FloatKind::F32,
        Some(v) => {
            let o = cx.object(v, "codegen")?;
            cx.keys(o, "codegen", &["float"])?;
            match o.get("float") {
                None => FloatKind::F32,
                Some(f) => match f.as_str() {
                    Some("f32") => FloatKind::F32,
                    Some("f64") => FloatKind::F64,
                    _ => return Err(cx.err("codegen.float", "must be \"f32\" or \"f64\"")),
                },
            }
        }
    };
    Ok(Spec {
        file: file.to_string(),
        hash,
        name,
        controller,
        problem,
        region_min,
        region_max,
        float,
    })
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

    fn bounds(&self, v: &Value, path: &str, len: usize) -> Result<Bounds, SpecError> {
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
        let horizon = if controller == ControllerKind::Dlqr {
            0
        } else {
            let h = root
                .get("horizon")
                .ok_or_else(|| self.err("horizon", "required: an integer N >= 1"))?;
            match h.as_u64() {
                Some(0) => return Err(self.err("horizon", "must be at least 1 (got 0)")),
                Some(k) if k as usize > MAX_HORIZON => {
                    return Err(self.err(
                        "horizon",
                        format!("{k} is absurd for an explicit solution (at most {MAX_HORIZON})"),
                    ))
                }
                Some(k) => k as usize,
                None => return Err(self.err("horizon", "must be an integer N >= 1")),
            }
        };
        let w = root
            .get("weights")
            .ok_or_else(|| self.err("weights", "required"))?;
        let wo = self.object(w, "weights")?;
        let allowed: &[&str] = if controller == ControllerKind::Dlqr {
            &["q", "r"]
        } else {
            &["q", "r", "terminal"]
        };
        self.keys(wo, "weights", allowed)?;
        let q = self.weight(
            wo.get("q")
                .ok_or_else(|| self.err("weights.q", "required"))?,
            "weights.q",
            n,
        )?;
        self.psd(&q, "weights.q")?;
        let r = self.weight(
            wo.get("r")
                .ok_or_else(|| self.err("weights.r", "required"))?,
            "weights.r",
            m,
        )?;
        self.pd(&r, "weights.r")?;
        let terminal = match wo.get("terminal") {
            None => Terminal::Lqr,
            Some(Value::String(s)) if s == "lqr" => Terminal::Lqr,
            Some(Value::String(s)) if s == "q" => Terminal::Q,
            Some(v @ Value::Array(_)) => {
                let p = self.matrix(v, "weights.terminal")?;
                self.shape(&p, "weights.terminal", n, n)?;
                self.symmetric(&p, "weights.terminal")?;
                self.psd(&p, "weights.terminal")?;
                Terminal::Matrix(p)
            }
            Some(_) => {
                return Err(self.err(
                    "weights.terminal",
                    "must be \"lqr\", \"q\" or an n×n matrix",
                ))
            }
        };
        let unbounded = |k: usize| vec![None; k];
        let (mut u_min, mut u_max, mut x_min, mut x_max) =
            (unbounded(m), unbounded(m), unbounded(n), unbounded(n));
        if let Some(c) = root.get("constraints") {
            let co = self.object(c, "constraints")?;
            self.keys(co, "constraints", &["u_min", "u_max", "x_min", "x_max"])?;
            for (key, len, dst) in [
                ("u_min", m, &mut u_min),
                ("u_max", m, &mut u_max),
                ("x_min", n, &mut x_min),
                ("x_max", n, &mut x_max),
            ] {
                if let Some(v) = co.get(key) {
                    *dst = self.bounds(v, &format!("constraints.{key}"), len)?;
                }
            }
            for (lo, hi, name) in [(&u_min, &u_max, "u"), (&x_min, &x_max, "x")] {
                for (i, (l, h)) in lo.iter().zip(hi.iter()).enumerate() {
                    if let (Some(l), Some(h)) = (l, h) {
                        if l > h {
                            return Err(self.err(
                                &format!("constraints.{name}_min[{i}]"),
                                format!("lower bound {l} exceeds upper bound {h}"),
                            ));
                        }
                    }
                }
            }
        }
        // Rows of G: every bounded input at k = 0 … N-1, every bounded state
        // at k = 1 … N.
        let bounded = |v: &Bounds| v.iter().filter(|b| b.is_some()).count();
        let per_step = bounded(&u_min) + bounded(&u_max) + bounded(&x_min) + bounded(&x_max);
        let entries = condensed_entries(horizon, n, m, horizon.saturating_mul(per_step));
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
            theta_min: Vec::new(),
            theta_max: Vec::new(),
        })
    }

    fn region(&self, v: Option<&Value>, n: usize) -> Result<(Vec<f64>, Vec<f64>), SpecError> {
        let v =
            v.ok_or_else(|| self.err("region", "required: {\"x_min\": [...], \"x_max\": [...]}"))?;
        let o = self.object(v, "region")?;
        self.keys(o, "region", &["x_min", "x_max"])?;
        let mut out = Vec::new();
        for key in ["x_min", "x_max"] {
            let p = format!("region.{key}");
            let x = self.vector(o.get(key).ok_or_else(|| self.err(&p, "required"))?, &p)?;
            if x.len() != n {
                return Err(self.err(&p, format!("must have {n} entries (got {})", x.len())));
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
        for i in 0..n {
            if lo[i] >= hi[i] {
                return Err(self.err(
                    &format!("region.x_min[{i}]"),
                    format!("must be below region.x_max[{i}] ({} >= {})", lo[i], hi[i]),
                ));
            }
            if !crate::ir::box_side_ok(lo[i], hi[i]) {
                return Err(self.err(
                    &format!("region.x_min[{i}]"),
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
