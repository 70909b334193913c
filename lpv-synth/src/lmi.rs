//! Gridded LPV H-infinity synthesis LMIs (Wu 1995 / LPVTools form with constant Lyapunov
//! matrices), posed as an SDP for clarabel's PSD cone.
//!
//! For every grid point, with `R` (the paper's Q) and `S` (the paper's P) common to all points,
//! the projected (Gahinet–Apkarian 1994, Thm 4.3) conditions in the gamma-linear form:
//!
//! ```text
//! [N_R 0]' [A R + R A'   R C1'   B1  ] [N_R 0]
//! [0   I]  [C1 R         -g I    D11 ] [0   I]  < 0,   N_R = ker [B2' D12']
//!          [B1'          D11'    -g I]
//!
//! [N_S 0]' [S A + A' S   S B1    C1' ] [N_S 0]
//! [0   I]  [B1' S        -g I    D11'] [0   I]  < 0,   N_S = ker [C2 D21]
//!          [C1           D11     -g I]
//!
//! [R I; I S] >= 0
//! ```
//!
//! For the normalised plant of the paper (D12 = [0 I], D21 = [0 I]', D11 = 0) these are
//! Theorem 1; the projected form accepts the S/KS plant as it is (D11 != 0, D12 = [0; W_KS(inf)]),
//! so no loop shifting is needed. Strictness is imposed as `<= -margin I` on row-normalised LMIs.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::DMatrix;

use crate::SynthError;
use crate::ss::{StateSpace, kernel_basis};

/// Partition of a generalised plant: inputs `[w; u]`, outputs `[z; y]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Partition {
    /// Exogenous inputs w.
    pub nw: usize,
    /// Control inputs u.
    pub nu: usize,
    /// Performance outputs z.
    pub nz: usize,
    /// Measured outputs y.
    pub ny: usize,
}

/// Blocks of a generalised plant.
#[derive(Clone, Debug)]
pub struct Blocks {
    /// State matrix.
    pub a: DMatrix<f64>,
    /// From w to the state.
    pub b1: DMatrix<f64>,
    /// From u to the state.
    pub b2: DMatrix<f64>,
    /// From the state to z.
    pub c1: DMatrix<f64>,
    /// From the state to y.
    pub c2: DMatrix<f64>,
    /// From w to z.
    pub d11: DMatrix<f64>,
    /// From u to z.
    pub d12: DMatrix<f64>,
    /// From w to y.
    pub d21: DMatrix<f64>,
}

impl Blocks {
    /// Splits a generalised plant into its blocks; requires D22 = 0 (strictly proper in u to y).
    pub fn split(p: &StateSpace, part: Partition) -> Result<Self, SynthError> {
        let Partition { nw, nu, nz, ny } = part;
        if p.nu() != nw + nu || p.ny() != nz + ny {
            return Err(SynthError::Dimension(format!(
                "generalised plant has {} inputs / {} outputs, partition says {}+{} / {}+{}",
                p.nu(),
                p.ny(),
                nw,
                nu,
                nz,
                ny
            )));
        }
        let d22 = p.d.view((nz, nw), (ny, nu));
        if d22.iter().any(|v| *v != 0.0) {
            return Err(SynthError::Dimension(
                "D22 must be zero (strictly proper plant from u to y)".into(),
            ));
        }
        Ok(Self {
            a: p.a.clone(),
            b1: p.b.columns(0, nw).into_owned(),
            b2: p.b.columns(nw, nu).into_owned(),
            c1: p.c.rows(0, nz).into_owned(),
            c2: p.c.rows(nz, ny).into_owned(),
            d11: p.d.view((0, 0), (nz, nw)).into_owned(),
            d12: p.d.view((0, nw), (nz, nu)).into_owned(),
            d21: p.d.view((nz, 0), (ny, nw)).into_owned(),
        })
    }
}

/// Solver knobs (serde so that they can live in the synthesis config).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SolverOptions {
    /// Strictness: every (row-normalised) synthesis LMI is imposed as `<= -margin I`.
    pub margin: f64,
    /// Bound on R and S in the first stage (keeps the problem bounded near gamma_opt).
    pub lyap_bound: f64,
    /// Relative gamma back-off before the well-conditioning stage (0.05-0.15 recommended).
    pub backoff: f64,
    /// Iteration limit of each solve.
    pub max_iter: u32,
    /// Time limit of each solve [s].
    pub time_limit_s: f64,
    /// Whether clarabel prints its iterations.
    pub verbose: bool,
    /// clarabel's chordal decomposition. The synthesis LMIs are dense, but the coupling and bound
    /// cones are sparse; decomposing those measurably helps convergence near gamma_opt (inner
    /// loop: 27 iterations instead of a stall and a retry), so it is on.
    pub chordal_decomposition: bool,
    /// Relative duality-gap tolerance of stage 1 (gamma minimisation). Interior-point methods
    /// stall near the optimal gamma of H-infinity problems, and gamma is backed off afterwards
    /// anyway, so 1e-5 is ample.
    pub gap_rel: f64,
    /// The relative duality gap up to which a stage-1 solve that clarabel stops on numerical
    /// trouble still counts as solved (its status is then AlmostSolved). Its gamma is then within
    /// that gap of the optimum; the back-off and stage 2, whose margin is checked on the data,
    /// make the certificate. Measured: the shipped loops' stage 1 stops at gaps of 1e-4 to 2e-3
    /// with R, S <= 1e5 I, and the kernel (OpenBLAS's, which rounds differently) decides which;
    /// with clarabel's default (5e-5) they were retried at a 10x tighter bound, 7-8 % above the
    /// Riccati optimum for the outer and planar loops.
    pub stalled_gap_rel: f64,
    /// Stage 2's margin counts only if it is at least this times the Lyapunov bound of its
    /// solve. clarabel resolves the margin only relative to the size of R and S (its feasibility
    /// tolerance is relative to ||b|| + ||x|| + ||s||, about 10x the bound); measured across
    /// OpenBLAS kernels the margin found at one bound spreads by up to 3e-10 x the bound (planar
    /// loop at 1e4: -5.6e-7 to +2.3e-6, positive on one kernel only), while the margins the shipped
    /// loops are certified with are 7.5e-9 (inner) to 8.5e-8 (planar) x their bound.
    pub margin_resolution: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            margin: 1e-7,
            lyap_bound: 1e4,
            backoff: 0.1,
            max_iter: 200,
            time_limit_s: 600.0,
            verbose: false,
            chordal_decomposition: true,
            gap_rel: 1e-5,
            stalled_gap_rel: 5e-3,
            margin_resolution: 1e-9,
        }
    }
}

/// Outcome of one SDP solve.
#[derive(Clone, Debug)]
pub struct SdpInfo {
    /// clarabel's status.
    pub status: String,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Solver time [s].
    pub solve_time_s: f64,
    /// The bound R, S <= b I of the solve that succeeded (`min_gamma` retries with tighter ones).
    pub lyap_bound: Option<f64>,
}

/// The LMI data of one grid point, precomputed once for both stages.
struct PointLmis {
    /// R-LMI: `G0 + sum r_k (a E_k b' + b E_k a') + g Gg >= 0` (sign already flipped).
    r_lmi: ConeData,
    s_lmi: ConeData,
}

/// A PSD cone `G0 + sum_k x_k G_k >= 0` whose linear part in R (or S) has the rank-two form
/// `a E b' + b E a'` and whose gamma part is `gg`.
struct ConeData {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    gg: DMatrix<f64>,
    g0: DMatrix<f64>,
    /// Positive normalisation applied to the whole cone (feasibility is unchanged).
    scale: f64,
}

fn sym_index(n: usize) -> Vec<(usize, usize)> {
    let mut v = Vec::with_capacity(n * (n + 1) / 2);
    for j in 0..n {
        for i in 0..=j {
            v.push((i, j));
        }
    }
    v
}

/// Symmetric matrix from its basis coordinates (`E_ij = e_i e_j' + e_j e_i'` for i != j).
pub fn unpack_sym(x: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    for (k, &(i, j)) in sym_index(n).iter().enumerate() {
        m[(i, j)] = x[k];
        m[(j, i)] = x[k];
    }
    m
}

fn build_point(p: &Blocks, part: Partition) -> Result<PointLmis, SynthError> {
    let n = p.a.nrows();
    let Partition { nw, nu, nz, ny } = part;
    // R side: N_R spans ker [B2' D12'] in (x, z) coordinates.
    let mut h = DMatrix::zeros(nu, n + nz);
    h.view_mut((0, 0), (nu, n)).copy_from(&p.b2.transpose());
    h.view_mut((0, n), (nu, nz)).copy_from(&p.d12.transpose());
    let nr = kernel_basis(&h).map_err(|_| {
        SynthError::Numerical("[B2' D12'] lacks full row rank: D12 must have full column rank (control weight needs a high-frequency gain)".into())
    })?;
    let kr = nr.ncols();
    let m = n + nz + nw;
    let mut t = DMatrix::zeros(m, kr + nw);
    t.view_mut((0, 0), (n + nz, kr)).copy_from(&nr);
    t.view_mut((n + nz, kr), (nw, nw))
        .copy_from(&DMatrix::identity(nw, nw));
    let mut j = DMatrix::zeros(m, n);
    j.view_mut((0, 0), (n, n)).copy_from(&p.a);
    j.view_mut((n, 0), (nz, n)).copy_from(&p.c1);
    let mut k = DMatrix::zeros(m, n);
    k.view_mut((0, 0), (n, n))
        .copy_from(&DMatrix::identity(n, n));
    let mut mc = DMatrix::zeros(m, m);
    mc.view_mut((0, n + nz), (n, nw)).copy_from(&p.b1);
    mc.view_mut((n, n + nz), (nz, nw)).copy_from(&p.d11);
    mc.view_mut((n + nz, 0), (nw, n))
        .copy_from(&p.b1.transpose());
    mc.view_mut((n + nz, n), (nw, nz))
        .copy_from(&p.d11.transpose());
    let mut mg = DMatrix::zeros(m, m);
    for i in n..m {
        mg[(i, i)] = 1.0;
    }
    // LMI F < 0 becomes -F >= 0: the R part flips sign through `a`.
    let r_lmi = ConeData::new(
        -(t.transpose() * &j),
        t.transpose() * &k,
        t.transpose() * &mg * &t,
        -(t.transpose() * &mc * &t),
    );

    // S side: N_S spans ker [C2 D21] in (x, w) coordinates.
    let mut v = DMatrix::zeros(ny, n + nw);
    v.view_mut((0, 0), (ny, n)).copy_from(&p.c2);
    v.view_mut((0, n), (ny, nw)).copy_from(&p.d21);
    let ns = kernel_basis(&v).map_err(|_| {
        SynthError::Numerical("[C2 D21] lacks full row rank: D21 must have full row rank".into())
    })?;
    let ks = ns.ncols();
    let mut t = DMatrix::zeros(m, ks + nz);
    t.view_mut((0, 0), (n + nw, ks)).copy_from(&ns);
    t.view_mut((n + nw, ks), (nz, nz))
        .copy_from(&DMatrix::identity(nz, nz));
    let mut j = DMatrix::zeros(m, n);
    j.view_mut((0, 0), (n, n)).copy_from(&p.a.transpose());
    j.view_mut((n, 0), (nw, n)).copy_from(&p.b1.transpose());
    let mut mc = DMatrix::zeros(m, m);
    mc.view_mut((0, n + nw), (n, nz))
        .copy_from(&p.c1.transpose());
    mc.view_mut((n, n + nw), (nw, nz))
        .copy_from(&p.d11.transpose());
    mc.view_mut((n + nw, 0), (nz, n)).copy_from(&p.c1);
    mc.view_mut((n + nw, n), (nz, nw)).copy_from(&p.d11);
    let s_lmi = ConeData::new(
        -(t.transpose() * &j),
        t.transpose() * &k,
        t.transpose() * &mg * &t,
        -(t.transpose() * &mc * &t),
    );
    Ok(PointLmis { r_lmi, s_lmi })
}

impl ConeData {
    fn new(a: DMatrix<f64>, b: DMatrix<f64>, gg: DMatrix<f64>, g0: DMatrix<f64>) -> Self {
        // Normalise so that the largest coefficient is about one: the LMIs of different grid
        // points (and of the two sides) then share one strictness margin.
        let lin = 2.0 * a.abs().max() * b.abs().max();
        let s = lin.max(gg.abs().max()).max(g0.abs().max());
        let scale = if s > 0.0 { 1.0 / s } else { 1.0 };
        Self {
            a,
            b,
            gg,
            g0,
            scale,
        }
    }

    fn dim(&self) -> usize {
        self.g0.nrows()
    }

    /// Coefficient matrix of basis element `(i, j)` of the Lyapunov variable.
    fn coeff(&self, i: usize, j: usize) -> DMatrix<f64> {
        let (ai, bj) = (self.a.column(i), self.b.column(j));
        let mut g = ai * bj.transpose();
        if i != j {
            let (aj, bi) = (self.a.column(j), self.b.column(i));
            g += aj * bi.transpose();
        }
        let gt = g.transpose();
        (g + gt) * self.scale
    }
}

/// svec in clarabel's convention: upper triangle, column-major, off-diagonals times sqrt(2).
pub fn svec(m: &DMatrix<f64>) -> Vec<f64> {
    let n = m.nrows();
    let mut v = Vec::with_capacity(n * (n + 1) / 2);
    let s2 = std::f64::consts::SQRT_2;
    for j in 0..n {
        for i in 0..=j {
            v.push(if i == j { m[(i, j)] } else { m[(i, j)] * s2 });
        }
    }
    v
}

/// Column-wise builder of the clarabel constraint `A x + s = b`, `s in K`.
struct SdpBuilder {
    ncols: usize,
    cols: Vec<Vec<(usize, f64)>>,
    b: Vec<f64>,
    /// The side of every PSD cone, in order.
    dims: Vec<usize>,
    /// Per cone: whether it is one of the strict conditions a certificate needs (the synthesis
    /// LMIs and, in stage 2, the coupling), as opposed to the box `R, S <= bound I`.
    strict: Vec<bool>,
}

/// How a cone enters the certificate of a solution (see [`Sdp::strict_margin`]).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    /// A synthesis LMI or the coupling: its smallest eigenvalue is the certified margin.
    Strict,
    /// The bound on R and S: it only keeps the problem bounded.
    Box,
}

impl SdpBuilder {
    fn new(ncols: usize) -> Self {
        Self {
            ncols,
            cols: vec![Vec::new(); ncols],
            b: Vec::new(),
            dims: Vec::new(),
            strict: Vec::new(),
        }
    }

    /// Adds the cone `g0 + sum_k x_k G_k >= 0`; `terms` gives (column, G_k).
    fn psd(
        &mut self,
        g0: &DMatrix<f64>,
        terms: impl Iterator<Item = (usize, DMatrix<f64>)>,
        role: Role,
    ) {
        let row0 = self.b.len();
        self.b.extend(svec(g0));
        for (col, g) in terms {
            for (r, v) in svec(&g).into_iter().enumerate() {
                if v != 0.0 {
                    // s = b - A x  =>  A column = -svec(G_k)
                    self.cols[col].push((row0 + r, -v));
                }
            }
        }
        self.dims.push(g0.nrows());
        self.strict.push(role == Role::Strict);
    }

    /// The assembled problem (clarabel's compressed columns).
    fn finish(self) -> Sdp {
        let m = self.b.len();
        let mut colptr = Vec::with_capacity(self.ncols + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for mut c in self.cols {
            c.sort_by_key(|e| e.0);
            for (r, v) in c {
                rowval.push(r);
                nzval.push(v);
            }
            colptr.push(rowval.len());
        }
        Sdp {
            a: CscMatrix::new(m, self.ncols, colptr, rowval, nzval),
            b: self.b,
            dims: self.dims,
            strict: self.strict,
        }
    }
}

/// When a solve counts as finished.
#[derive(Clone, Copy)]
struct Stop {
    /// clarabel's duality-gap tolerance (relative and absolute).
    gap: f64,
    /// The gap up to which an iterate at which clarabel stops on numerical trouble still counts
    /// as solved (clarabel's reduced tolerance: status AlmostSolved).
    stalled_gap: f64,
    /// A stopped iterate outside that gap is still taken if every cone holds to `-feasible_tol`.
    feasible_tol: f64,
}

/// An SDP `min q'x` s.t. `b - A x` in the PSD cones.
struct Sdp {
    a: CscMatrix<f64>,
    b: Vec<f64>,
    /// The side of every PSD cone, in order.
    dims: Vec<usize>,
    strict: Vec<bool>,
}

impl Sdp {
    fn solve(
        &self,
        q: &[f64],
        opts: &SolverOptions,
        stop: Stop,
    ) -> Result<(Vec<f64>, SdpInfo), SynthError> {
        let p = CscMatrix::zeros((self.a.n, self.a.n));
        let settings: DefaultSettings<f64> = DefaultSettingsBuilder::default()
            .verbose(opts.verbose)
            .max_iter(opts.max_iter)
            .time_limit(opts.time_limit_s)
            .chordal_decomposition_enable(opts.chordal_decomposition)
            .tol_gap_rel(stop.gap)
            .tol_gap_abs(stop.gap)
            .reduced_tol_gap_rel(stop.stalled_gap)
            .reduced_tol_gap_abs(stop.stalled_gap)
            .build()
            .map_err(|e| SynthError::Config(format!("solver settings: {e:?}")))?;
        let cones: Vec<SupportedConeT<f64>> = self
            .dims
            .iter()
            .map(|&d| SupportedConeT::PSDTriangleConeT(d))
            .collect();
        let mut solver = DefaultSolver::new(&p, q, &self.a, &self.b, &cones, settings)
            .map_err(|e| SynthError::Numerical(format!("clarabel setup: {e:?}")))?;
        solver.solve();
        let sol = &solver.solution;
        let info = SdpInfo {
            status: format!("{:?}", sol.status),
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
            lyap_bound: None,
        };
        let fail = |status: SolverStatus| SynthError::Solver {
            status: format!("{status:?}"),
            iterations: sol.iterations,
            solve_time_s: sol.solve_time,
            cause: likely_cause(status).into(),
        };
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Ok((sol.x.clone(), info)),
            // Near the optimal gamma of an H-infinity problem the interior-point iteration often
            // stalls. Within `stalled_gap` clarabel itself reports AlmostSolved; a stopped iterate
            // further out is still usable if it is feasible: checked here on the unscaled data.
            // The status is reported as it was.
            status @ (SolverStatus::InsufficientProgress
            | SolverStatus::NumericalError
            | SolverStatus::MaxIterations
            | SolverStatus::MaxTime) => {
                if self
                    .min_eigs(&sol.x)
                    .iter()
                    .all(|&e| e >= -stop.feasible_tol)
                {
                    Ok((sol.x.clone(), info))
                } else {
                    Err(fail(status))
                }
            }
            status => Err(fail(status)),
        }
    }

    /// The smallest eigenvalue of `b - A x` in every cone.
    fn min_eigs(&self, x: &[f64]) -> Vec<f64> {
        let mut s = self.b.clone();
        for (col, &xv) in x.iter().enumerate() {
            for k in self.a.colptr[col]..self.a.colptr[col + 1] {
                s[self.a.rowval[k]] -= self.a.nzval[k] * xv;
            }
        }
        let mut off = 0;
        let mut out = Vec::with_capacity(self.dims.len());
        for &d in &self.dims {
            let len = d * (d + 1) / 2;
            out.push(
                unsvec(&s[off..off + len], d)
                    .symmetric_eigen()
                    .eigenvalues
                    .min(),
            );
            off += len;
        }
        out
    }

    /// The margin `x` certifies with its margin variable `t_col` set to zero: the smallest
    /// eigenvalue of any strict cone, computed from the data (not the solver's own `t`, which
    /// is only as accurate as its tolerances; see [`solve`]).
    fn strict_margin(&self, x: &[f64], t_col: usize) -> f64 {
        let mut x0 = x.to_vec();
        x0[t_col] = 0.0;
        self.min_eigs(&x0)
            .into_iter()
            .zip(&self.strict)
            .filter(|(_, strict)| **strict)
            .map(|(e, _)| e)
            .fold(f64::INFINITY, f64::min)
    }
}

/// Inverse of [`svec`].
pub fn unsvec(v: &[f64], d: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(d, d);
    let mut k = 0;
    let r2 = std::f64::consts::FRAC_1_SQRT_2;
    for j in 0..d {
        for i in 0..=j {
            if i == j {
                m[(i, i)] = v[k];
            } else {
                m[(i, j)] = v[k] * r2;
                m[(j, i)] = v[k] * r2;
            }
            k += 1;
        }
    }
    m
}

fn last_solve_time(e: &SynthError) -> f64 {
    match e {
        SynthError::Solver { solve_time_s, .. } => *solve_time_s,
        _ => 0.0,
    }
}

/// Solver stops that a re-scaled retry may cure (as opposed to certificates of infeasibility).
fn is_numerical(e: &SynthError) -> bool {
    matches!(e, SynthError::Solver { status, .. }
        if status.contains("NumericalError") || status.contains("InsufficientProgress")
            || status.contains("MaxIterations"))
}

fn likely_cause(status: SolverStatus) -> &'static str {
    match status {
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            "the LMIs are infeasible: the plant is not stabilisable/detectable at some grid point \
             or the requested bandwidth/roll-off is beyond what one common Lyapunov pair allows \
             (try a lower bandwidth, larger peak or control allowance, or a finer look at the worst point)"
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            "the SDP is unbounded: gamma or the Lyapunov variables are not bounded (lyap_bound too large?)"
        }
        SolverStatus::MaxIterations | SolverStatus::MaxTime => {
            "the solver ran out of iterations/time: usually a badly scaled realisation \
             (balance the plant; companion-form realisations are a known cause)"
        }
        _ => {
            "numerical trouble in the interior-point iteration: usually a badly scaled or \
             unbalanced realisation (companion forms), or a grid point where the plant is \
             nearly uncontrollable"
        }
    }
}

/// Solution of the gridded LMIs.
#[derive(Clone, Debug)]
pub struct LmiSolution {
    /// The common Lyapunov matrix R (X of the Wu form).
    pub r: DMatrix<f64>,
    /// The common Lyapunov matrix S (Y of the Wu form).
    pub s: DMatrix<f64>,
    /// Minimised gamma (stage 1).
    pub gamma_opt: f64,
    /// Backed-off gamma at which R, S were recomputed (stage 2); the controllers meet it.
    pub gamma: f64,
    /// Smallest eigenvalue of [R I; I S] after stage 2.
    pub coupling_min_eig: f64,
    /// The gamma minimisation.
    pub stage1: SdpInfo,
    /// The well-conditioning re-solve at the backed-off gamma.
    pub stage2: Option<SdpInfo>,
}

/// Iterations and solver time of the attempts so far (every report counts the whole cost).
#[derive(Clone, Copy, Default)]
struct Spent {
    iterations: u32,
    solve_time_s: f64,
}

impl Spent {
    fn add(&mut self, info: &SdpInfo) {
        self.iterations += info.iterations;
        self.solve_time_s += info.solve_time_s;
    }

    fn add_failure(&mut self, e: &SynthError) {
        if let SynthError::Solver { iterations, .. } = e {
            self.iterations += iterations;
        }
        self.solve_time_s += last_solve_time(e);
    }

    /// `info` with the cost of the earlier attempts added.
    fn charge(self, mut info: SdpInfo) -> SdpInfo {
        info.iterations += self.iterations;
        info.solve_time_s += self.solve_time_s;
        info
    }
}

/// The Lyapunov bounds `R, S <= b I` tried in turn: the configured one, then 10x and 100x
/// tighter. Near gamma_opt the Lyapunov variables want to grow without bound in some directions
/// (plant and weight poles near the imaginary axis), which is what makes the interior-point
/// iteration stall; a tighter bound is a better-conditioned problem at some cost in gamma.
fn bounds(opts: &SolverOptions) -> [f64; 3] {
    [
        opts.lyap_bound,
        opts.lyap_bound * 0.1,
        opts.lyap_bound * 0.01,
    ]
}

/// "after 1 retry with a tighter Lyapunov bound, now 1e3" for the `attempt`-th bound.
fn retried(status: &str, attempt: usize, bound: f64) -> String {
    match attempt {
        0 => status.to_string(),
        1 => format!("{status} (after 1 retry with a tighter Lyapunov bound, now {bound:.0e})"),
        k => format!("{status} (after {k} retries with a tighter Lyapunov bound, now {bound:.0e})"),
    }
}

/// The Lyapunov matrices of a solution vector (R, then S, in basis coordinates).
fn lyapunov_pair(x: &[f64], n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let nv = n * (n + 1) / 2;
    (unpack_sym(&x[0..nv], n), unpack_sym(&x[nv..2 * nv], n))
}

/// A solved stage: R, S, its gamma and the solve's report.
struct StageSolution {
    r: DMatrix<f64>,
    s: DMatrix<f64>,
    gamma: f64,
    info: SdpInfo,
}

/// Stage 1 at one Lyapunov bound: minimise gamma.
fn stage1(
    lmis: &[PointLmis],
    n: usize,
    bound: f64,
    opts: &SolverOptions,
) -> Result<StageSolution, SynthError> {
    let nv = n * (n + 1) / 2;
    let ig = 2 * nv;
    let mut sdp = SdpBuilder::new(2 * nv + 1);
    add_lmis(&mut sdp, lmis, n, Some(Gamma::Variable(ig)), opts.margin);
    add_coupling(&mut sdp, n, None);
    add_bounds(&mut sdp, n, bound);
    let mut q = vec![0.0; 2 * nv + 1];
    q[ig] = 1.0;
    let stop = Stop {
        gap: opts.gap_rel,
        stalled_gap: opts.stalled_gap_rel,
        feasible_tol: 0.5 * opts.margin,
    };
    let (x, mut info) = sdp.finish().solve(&q, opts, stop)?;
    info.lyap_bound = Some(bound);
    let (r, s) = lyapunov_pair(&x, n);
    Ok(StageSolution {
        r,
        s,
        gamma: x[ig],
        info,
    })
}

/// Stage 1 only: the minimal gamma over common (R, S) for the given grid plants.
pub fn min_gamma(
    plants: &[Blocks],
    part: Partition,
    opts: &SolverOptions,
) -> Result<(DMatrix<f64>, DMatrix<f64>, f64, SdpInfo), SynthError> {
    let (n, lmis) = point_lmis(plants, part)?;
    // On a numerical failure retry with the bound lowered, twice, before giving up with the
    // first error.
    let mut first_err = None;
    let mut spent = Spent::default();
    for (attempt, bound) in bounds(opts).into_iter().enumerate() {
        match stage1(&lmis, n, bound, opts) {
            Ok(mut s1) => {
                s1.info = spent.charge(s1.info);
                s1.info.status = retried(&s1.info.status, attempt, bound);
                return Ok((s1.r, s1.s, s1.gamma, s1.info));
            }
            Err(e @ SynthError::Solver { .. }) if is_numerical(&e) => {
                spent.add_failure(&e);
                first_err.get_or_insert(e);
            }
            Err(e) => return Err(e),
        }
    }
    Err(first_err.unwrap_or_else(|| SynthError::Numerical("stage 1 failed".into())))
}

fn point_lmis(plants: &[Blocks], part: Partition) -> Result<(usize, Vec<PointLmis>), SynthError> {
    let n = plants
        .first()
        .ok_or_else(|| SynthError::Config("no grid points".into()))?
        .a
        .nrows();
    let lmis = plants
        .iter()
        .map(|p| build_point(p, part))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((n, lmis))
}

/// Stage 2 after `s1`: at gamma_opt backed off, maximise one margin t of every (normalised)
/// synthesis LMI and of the smallest eigenvalue of the coupling. That moves the solution to the
/// middle of the feasible set that the back-off opened, which is what the reconstruction needs.
/// The solution counts only if the margin it certifies, computed from the data, is at least
/// `opts.margin` and resolved ([`SolverOptions::margin_resolution`]): clarabel's own t is only as
/// accurate as its feasibility tolerance, and a margin below the resolution is a different
/// answer on another BLAS kernel. If it does not, retry with a looser bound, then with 1.5x the
/// back-off (still within 5-15 % for the default 0.1). `Ok(Err(t))`: no attempt certified a
/// margin, `t` the last margin found.
fn stage2(
    lmis: &[PointLmis],
    n: usize,
    s1: &StageSolution,
    opts: &SolverOptions,
    spent: &mut Spent,
) -> Result<Result<StageSolution, f64>, SynthError> {
    let nv = n * (n + 1) / 2;
    let it = 2 * nv;
    let kappa1 =
        s1.r.clone()
            .symmetric_eigen()
            .eigenvalues
            .max()
            .max(s1.s.clone().symmetric_eigen().eigenvalues.max())
            .max(1.0);
    let attempts = [
        (opts.backoff, 1.0),
        (opts.backoff, 10.0),
        (opts.backoff * 1.5, 10.0),
    ];
    let stop = Stop {
        gap: 1e-7,
        stalled_gap: 5e-5,
        feasible_tol: 0.0,
    };
    let mut last = f64::NAN;
    for (backoff, kf) in attempts {
        let gamma = s1.gamma * (1.0 + backoff);
        let bound = kappa1 * kf;
        let mut sdp = SdpBuilder::new(2 * nv + 1);
        add_lmis(&mut sdp, lmis, n, Some(Gamma::Fixed(gamma, it)), 0.0);
        add_coupling(&mut sdp, n, Some(it));
        add_bounds(&mut sdp, n, bound);
        let mut q = vec![0.0; 2 * nv + 1];
        q[it] = -1.0;
        let sdp = sdp.finish();
        match sdp.solve(&q, opts, stop) {
            Ok((x, info)) => {
                spent.add(&info);
                last = sdp.strict_margin(&x, it);
                if last >= opts.margin.max(opts.margin_resolution * bound) {
                    let (r, s) = lyapunov_pair(&x, n);
                    let info = SdpInfo {
                        iterations: spent.iterations,
                        solve_time_s: spent.solve_time_s,
                        ..info
                    };
                    return Ok(Ok(StageSolution { r, s, gamma, info }));
                }
            }
            Err(e) if is_numerical(&e) => spent.add_failure(&e),
            Err(e) => return Err(e),
        }
    }
    Ok(Err(last))
}

/// Both stages: minimise gamma, back it off, then maximise the smallest eigenvalue of the
/// coupling matrix with R, S no larger than in stage 1 (a bounded condition number for the
/// reconstruction, which inverts I - R S). When stage 2 certifies no margin, both stages are
/// solved again with the next tighter Lyapunov bound ([`bounds`]).
pub fn solve(
    plants: &[Blocks],
    part: Partition,
    opts: &SolverOptions,
) -> Result<LmiSolution, SynthError> {
    let (n, lmis) = point_lmis(plants, part)?;
    let mut first_err = None;
    let mut spent1 = Spent::default();
    let mut last = None;
    for (attempt, bound) in bounds(opts).into_iter().enumerate() {
        let mut s1 = match stage1(&lmis, n, bound, opts) {
            Ok(s1) => s1,
            Err(e @ SynthError::Solver { .. }) if is_numerical(&e) => {
                spent1.add_failure(&e);
                first_err.get_or_insert(e);
                continue;
            }
            Err(e) => return Err(e),
        };
        let mut spent2 = Spent::default();
        match stage2(&lmis, n, &s1, opts, &mut spent2)? {
            Ok(s2) => {
                s1.info = spent1.charge(s1.info);
                s1.info.status = retried(&s1.info.status, attempt, bound);
                let coupling_min_eig = coupling(&s2.r, &s2.s).symmetric_eigen().eigenvalues.min();
                return Ok(LmiSolution {
                    r: s2.r,
                    s: s2.s,
                    gamma_opt: s1.gamma,
                    gamma: s2.gamma,
                    coupling_min_eig,
                    stage1: s1.info,
                    stage2: Some(s2.info),
                });
            }
            Err(t) => {
                // Both stages' cost goes into the report of the bound that succeeds.
                spent1.add(&s1.info);
                spent1.iterations += spent2.iterations;
                spent1.solve_time_s += spent2.solve_time_s;
                last = Some((t, s1.gamma, bound));
            }
        }
    }
    match (last, first_err) {
        (Some((t, gamma_opt, bound)), _) => Err(SynthError::Numerical(format!(
            "well-conditioning stage certified no margin (last {t:.3e}, needed {:.0e} and \
             {:.0e} x the Lyapunov bound) up to gamma = {:.4} with R, S <= {bound:.0e} I: \
             increase the back-off",
            opts.margin,
            opts.margin_resolution,
            gamma_opt * (1.0 + opts.backoff * 1.5)
        ))),
        (None, Some(e)) => Err(e),
        (None, None) => Err(SynthError::Numerical("stage 1 failed".into())),
    }
}

/// The coupling matrix `[R I; I S]` (positive semidefinite exactly when a controller of the
/// plant's order exists for R, S).
pub fn coupling(r: &DMatrix<f64>, s: &DMatrix<f64>) -> DMatrix<f64> {
    let n = r.nrows();
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(r);
    m.view_mut((n, n), (n, n)).copy_from(s);
    m.view_mut((0, n), (n, n))
        .copy_from(&DMatrix::identity(n, n));
    m.view_mut((n, 0), (n, n))
        .copy_from(&DMatrix::identity(n, n));
    m
}

/// How gamma enters [`add_lmis`].
enum Gamma {
    /// Decision variable in this column.
    Variable(usize),
    /// Fixed value; the column holds the strictness margin variable t (`<= -t I`).
    Fixed(f64, usize),
}

/// Adds the two LMIs of every grid point.
fn add_lmis(sdp: &mut SdpBuilder, lmis: &[PointLmis], n: usize, gamma: Option<Gamma>, margin: f64) {
    let nv = n * (n + 1) / 2;
    let idx = sym_index(n);
    for pl in lmis {
        for (cone, off) in [(&pl.r_lmi, 0usize), (&pl.s_lmi, nv)] {
            let d = cone.dim();
            let mut g0 = &cone.g0 * cone.scale - DMatrix::<f64>::identity(d, d) * margin;
            let lin = idx
                .iter()
                .enumerate()
                .map(|(k, &(i, j))| (off + k, cone.coeff(i, j)));
            let extra = match gamma {
                Some(Gamma::Variable(ig)) => Some((ig, &cone.gg * cone.scale)),
                Some(Gamma::Fixed(g, it)) => {
                    g0 += &cone.gg * (cone.scale * g);
                    Some((it, -DMatrix::<f64>::identity(d, d)))
                }
                None => None,
            };
            sdp.psd(&g0, lin.chain(extra), Role::Strict);
        }
    }
}

/// `[R I; I S] - t I >= 0` (t a variable when `t_col` is given, else 0).
fn add_coupling(sdp: &mut SdpBuilder, n: usize, t_col: Option<usize>) {
    let nv = n * (n + 1) / 2;
    let mut g0 = DMatrix::zeros(2 * n, 2 * n);
    for i in 0..n {
        g0[(i, n + i)] = 1.0;
        g0[(n + i, i)] = 1.0;
    }
    let idx = sym_index(n);
    let place = |i: usize, j: usize, off: usize| {
        let mut g = DMatrix::zeros(2 * n, 2 * n);
        g[(off + i, off + j)] = 1.0;
        g[(off + j, off + i)] = 1.0;
        g
    };
    let terms_r = idx
        .iter()
        .enumerate()
        .map(move |(k, &(i, j))| (k, place(i, j, 0)));
    let terms_s = idx
        .iter()
        .enumerate()
        .map(move |(k, &(i, j))| (nv + k, place(i, j, n)));
    match t_col {
        Some(it) => {
            let t = std::iter::once((it, -DMatrix::<f64>::identity(2 * n, 2 * n)));
            sdp.psd(&g0, terms_r.chain(terms_s).chain(t), Role::Strict);
        }
        // Stage 1 asks only [R I; I S] >= 0 (a controller of the plant's order exists).
        None => sdp.psd(&g0, terms_r.chain(terms_s), Role::Box),
    }
}

/// `bound I - R >= 0` and `bound I - S >= 0`.
fn add_bounds(sdp: &mut SdpBuilder, n: usize, bound: f64) {
    let nv = n * (n + 1) / 2;
    let idx = sym_index(n);
    let g0 = DMatrix::<f64>::identity(n, n) * bound;
    for off in [0, nv] {
        let terms = idx.iter().enumerate().map(move |(k, &(i, j))| {
            let mut g = DMatrix::zeros(n, n);
            g[(i, j)] = -1.0;
            g[(j, i)] = -1.0;
            (off + k, g)
        });
        sdp.psd(&g0, terms, Role::Box);
    }
}

/// The stage-1 cones in a tool-neutral form, for posing the same SDP elsewhere (the cvxpy
/// benchmark): per cone `scale * (g0 + a R b' + b R a' + gamma gg) - margin I >= 0`, where the
/// Lyapunov variable is R for `side == "R"` and S for `side == "S"`.
pub fn stage1_data(plants: &[Blocks], part: Partition) -> Result<serde_json::Value, SynthError> {
    let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect())
            .collect()
    };
    let mut cones = Vec::new();
    for p in plants {
        let pl = build_point(p, part)?;
        for (side, c) in [("R", &pl.r_lmi), ("S", &pl.s_lmi)] {
            cones.push(serde_json::json!({
                "side": side,
                "a": rows(&c.a),
                "b": rows(&c.b),
                "gg": rows(&c.gg),
                "g0": rows(&c.g0),
                "scale": c.scale,
            }));
        }
    }
    Ok(serde_json::json!({
        "n": plants.first().map_or(0, |p| p.a.nrows()),
        "cones": cones,
    }))
}
