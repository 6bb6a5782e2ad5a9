//! A thin, safe wrapper over IPOPT's C interface (`IpStdCInterface.h`,
//! Debian's coinor-libipopt-dev 3.11, linked with `-lipopt`).
//!
//! A problem implements [`Nlp`]; [`solve`] creates the IPOPT problem, sets
//! the options, runs it and frees it. Callbacks catch panics (a panic
//! becomes a failed evaluation, never an unwind into C).

use std::ffi::{c_int, c_void, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

type Number = f64;
type Index = c_int;
type Bool = c_int;

#[repr(C)]
struct IpoptProblemInfo {
    _private: [u8; 0],
}
type IpoptProblem = *mut IpoptProblemInfo;

type EvalF = extern "C" fn(Index, *mut Number, Bool, *mut Number, *mut c_void) -> Bool;
type EvalGradF = extern "C" fn(Index, *mut Number, Bool, *mut Number, *mut c_void) -> Bool;
type EvalG = extern "C" fn(Index, *mut Number, Bool, Index, *mut Number, *mut c_void) -> Bool;
type EvalJacG = extern "C" fn(
    Index,
    *mut Number,
    Bool,
    Index,
    Index,
    *mut Index,
    *mut Index,
    *mut Number,
    *mut c_void,
) -> Bool;
type EvalH = extern "C" fn(
    Index,
    *mut Number,
    Bool,
    Number,
    Index,
    *mut Number,
    Bool,
    Index,
    *mut Index,
    *mut Index,
    *mut Number,
    *mut c_void,
) -> Bool;
type Intermediate = extern "C" fn(
    Index,
    Index,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Number,
    Index,
    *mut c_void,
) -> Bool;

#[link(name = "ipopt")]
extern "C" {
    #[allow(clippy::too_many_arguments)]
    fn CreateIpoptProblem(
        n: Index,
        x_l: *mut Number,
        x_u: *mut Number,
        m: Index,
        g_l: *mut Number,
        g_u: *mut Number,
        nele_jac: Index,
        nele_hess: Index,
        index_style: Index,
        eval_f: EvalF,
        eval_g: EvalG,
        eval_grad_f: EvalGradF,
        eval_jac_g: EvalJacG,
        eval_h: EvalH,
    ) -> IpoptProblem;
    fn FreeIpoptProblem(p: IpoptProblem);
    fn AddIpoptStrOption(p: IpoptProblem, keyword: *mut i8, val: *mut i8) -> Bool;
    fn AddIpoptNumOption(p: IpoptProblem, keyword: *mut i8, val: Number) -> Bool;
    fn AddIpoptIntOption(p: IpoptProblem, keyword: *mut i8, val: c_int) -> Bool;
    fn SetIntermediateCallback(p: IpoptProblem, cb: Intermediate) -> Bool;
    #[allow(clippy::too_many_arguments)]
    fn IpoptSolve(
        p: IpoptProblem,
        x: *mut Number,
        g: *mut Number,
        obj_val: *mut Number,
        mult_g: *mut Number,
        mult_x_l: *mut Number,
        mult_x_u: *mut Number,
        user_data: *mut c_void,
    ) -> c_int;
}

/// A nonlinear program min f(x) s.t. g_L ≤ g(x) ≤ g_U, x_L ≤ x ≤ x_U, with a
/// sparse constraint Jacobian and, optionally, the exact sparse Hessian of
/// the Lagrangian (else IPOPT's L-BFGS approximation).
pub trait Nlp {
    /// Number of variables.
    fn n(&self) -> usize;
    /// Number of constraints.
    fn m(&self) -> usize;
    /// Variable bounds (lower, upper).
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Constraint bounds (lower, upper).
    fn constraint_bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// The Jacobian's structure: (row, column) of each entry, in the order
    /// [`Nlp::jacobian`] fills them.
    fn jacobian_structure(&self) -> Vec<(usize, usize)>;
    /// The objective.
    fn objective(&mut self, x: &[f64]) -> Option<f64>;
    /// The objective's gradient into `grad`.
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> Option<()>;
    /// The constraints into `g`.
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> Option<()>;
    /// The Jacobian's values into `values` (order of the structure).
    fn jacobian(&mut self, x: &[f64], values: &mut [f64]) -> Option<()>;
    /// The lower-triangle structure of the Lagrangian's Hessian, `None` for
    /// a limited-memory approximation.
    fn hessian_structure(&self) -> Option<Vec<(usize, usize)>> {
        None
    }
    /// The Hessian of σ·f + λᵀg into `values` (order of the structure).
    fn hessian(&mut self, x: &[f64], sigma: f64, lambda: &[f64], values: &mut [f64]) -> Option<()> {
        let _ = (x, sigma, lambda, values);
        None
    }
    /// Called once per IPOPT iteration; return false to stop.
    fn iteration(&mut self, iter: usize, objective: f64, inf_pr: f64, inf_du: f64) -> bool {
        let _ = (iter, objective, inf_pr, inf_du);
        true
    }
}

/// IPOPT's return status (`ApplicationReturnStatus`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Status(pub i32);

impl Status {
    /// IPOPT's name of the status.
    pub fn name(self) -> &'static str {
        match self.0 {
            0 => "Solve_Succeeded",
            1 => "Solved_To_Acceptable_Level",
            2 => "Infeasible_Problem_Detected",
            3 => "Search_Direction_Becomes_Too_Small",
            4 => "Diverging_Iterates",
            5 => "User_Requested_Stop",
            6 => "Feasible_Point_Found",
            -1 => "Maximum_Iterations_Exceeded",
            -2 => "Restoration_Failed",
            -3 => "Error_In_Step_Computation",
            -4 => "Maximum_CpuTime_Exceeded",
            -10 => "Not_Enough_Degrees_Of_Freedom",
            -11 => "Invalid_Problem_Definition",
            -12 => "Invalid_Option",
            -13 => "Invalid_Number_Detected",
            -100 => "Unrecoverable_Exception",
            -101 => "NonIpopt_Exception_Thrown",
            -102 => "Insufficient_Memory",
            -199 => "Internal_Error",
            _ => "Unknown_Status",
        }
    }
    /// Solved (to the tolerance or to the acceptable level).
    pub fn solved(self) -> bool {
        self.0 == 0 || self.0 == 1
    }
}

/// An IPOPT option.
#[derive(Clone, Debug)]
pub enum Opt {
    /// A numeric option.
    Num(&'static str, f64),
    /// An integer option.
    Int(&'static str, i32),
    /// A string option.
    Str(&'static str, &'static str),
}

/// What a solve returned.
#[derive(Clone, Debug)]
pub struct Solution {
    /// The final iterate.
    pub x: Vec<f64>,
    /// The objective there.
    pub objective: f64,
    /// IPOPT's status.
    pub status: Status,
    /// Iterations taken.
    pub iterations: usize,
}

struct Ctx<'a> {
    nlp: &'a mut dyn Nlp,
    iterations: usize,
}

fn ctx<'a>(p: *mut c_void) -> &'a mut Ctx<'a> {
    // SAFETY: `p` is the `Ctx` that `solve` passes as user data; IPOPT hands
    // it back unchanged to the callbacks, which run while `solve` holds it.
    unsafe { &mut *(p as *mut Ctx<'a>) }
}

fn guarded(f: impl FnOnce() -> Option<()>) -> Bool {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Some(())) => 1,
        _ => 0,
    }
}

extern "C" fn eval_f(n: Index, x: *mut Number, _: Bool, obj: *mut Number, u: *mut c_void) -> Bool {
    guarded(|| {
        // SAFETY: IPOPT passes arrays of the sizes it was given.
        let x = unsafe { std::slice::from_raw_parts(x, n as usize) };
        let v = ctx(u).nlp.objective(x)?;
        unsafe { *obj = v };
        Some(())
    })
}

extern "C" fn eval_grad_f(
    n: Index,
    x: *mut Number,
    _: Bool,
    grad: *mut Number,
    u: *mut c_void,
) -> Bool {
    guarded(|| {
        // SAFETY: as in `eval_f`.
        let (x, g) = unsafe {
            (
                std::slice::from_raw_parts(x, n as usize),
                std::slice::from_raw_parts_mut(grad, n as usize),
            )
        };
        ctx(u).nlp.gradient(x, g)
    })
}

extern "C" fn eval_g(
    n: Index,
    x: *mut Number,
    _: Bool,
    m: Index,
    g: *mut Number,
    u: *mut c_void,
) -> Bool {
    guarded(|| {
        // SAFETY: as in `eval_f`.
        let (x, g) = unsafe {
            (
                std::slice::from_raw_parts(x, n as usize),
                std::slice::from_raw_parts_mut(g, m as usize),
            )
        };
        ctx(u).nlp.constraints(x, g)
    })
}

extern "C" fn eval_jac_g(
    n: Index,
    x: *mut Number,
    _: Bool,
    _m: Index,
    nele: Index,
    rows: *mut Index,
    cols: *mut Index,
    values: *mut Number,
    u: *mut c_void,
) -> Bool {
    guarded(|| {
        let c = ctx(u);
        if values.is_null() {
            // SAFETY: IPOPT asks for the structure with arrays of nele entries.
            let (r, k) = unsafe {
                (
                    std::slice::from_raw_parts_mut(rows, nele as usize),
                    std::slice::from_raw_parts_mut(cols, nele as usize),
                )
            };
            for (i, (row, col)) in c.nlp.jacobian_structure().into_iter().enumerate() {
                r[i] = row as Index;
                k[i] = col as Index;
            }
            Some(())
        } else {
            // SAFETY: as in `eval_f`.
            let (x, v) = unsafe {
                (
                    std::slice::from_raw_parts(x, n as usize),
                    std::slice::from_raw_parts_mut(values, nele as usize),
                )
            };
            c.nlp.jacobian(x, v)
        }
    })
}

extern "C" fn eval_h(
    n: Index,
    x: *mut Number,
    _: Bool,
    sigma: Number,
    m: Index,
    lambda: *mut Number,
    _: Bool,
    nele: Index,
    rows: *mut Index,
    cols: *mut Index,
    values: *mut Number,
    u: *mut c_void,
) -> Bool {
    guarded(|| {
        let c = ctx(u);
        if values.is_null() {
            // SAFETY: IPOPT asks for the structure with arrays of nele entries.
            let (r, k) = unsafe {
                (
                    std::slice::from_raw_parts_mut(rows, nele as usize),
                    std::slice::from_raw_parts_mut(cols, nele as usize),
                )
            };
            for (i, (row, col)) in c.nlp.hessian_structure()?.into_iter().enumerate() {
                r[i] = row as Index;
                k[i] = col as Index;
            }
            Some(())
        } else {
            // SAFETY: as in `eval_f`; lambda has m entries.
            let (x, l, v) = unsafe {
                (
                    std::slice::from_raw_parts(x, n as usize),
                    std::slice::from_raw_parts(lambda, m as usize),
                    std::slice::from_raw_parts_mut(values, nele as usize),
                )
            };
            c.nlp.hessian(x, sigma, l, v)
        }
    })
}

extern "C" fn intermediate(
    _alg_mod: Index,
    iter: Index,
    obj: Number,
    inf_pr: Number,
    inf_du: Number,
    _mu: Number,
    _d_norm: Number,
    _reg: Number,
    _alpha_du: Number,
    _alpha_pr: Number,
    _ls: Index,
    u: *mut c_void,
) -> Bool {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let c = ctx(u);
        c.iterations = iter.max(0) as usize;
        c.nlp.iteration(c.iterations, obj, inf_pr, inf_du)
    }));
    Bool::from(r.unwrap_or(false))
}

/// The lock that keeps IPOPT solves in this process one at a time (see
/// [`solve`]).
pub static IPOPT_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Solves `nlp` from `x0` with IPOPT and the given options (a limited-memory
/// Hessian where `nlp` gives none).
///
/// Returns `None` if IPOPT refused to create the problem.
///
/// IPOPT 3.11 with MUMPS keeps global state (MUMPS's Fortran work arrays),
/// so two solves at once in one process crash: every solve in this process
/// holds [`IPOPT_LOCK`] from the problem's creation to its release, and
/// solves from several threads run one after the other.
pub fn solve(nlp: &mut dyn Nlp, x0: &[f64], options: &[Opt]) -> Option<Solution> {
    // A panic in another solve (caught in the callbacks, so rare) leaves
    // nothing half-done that this one reads: the lock only orders solves.
    let _one_at_a_time = IPOPT_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let (n, m) = (nlp.n(), nlp.m());
    let (mut xl, mut xu) = nlp.bounds();
    let (mut gl, mut gu) = nlp.constraint_bounds();
    let nele_jac = nlp.jacobian_structure().len();
    let nele_hess = nlp.hessian_structure().map_or(0, |h| h.len());
    assert!(xl.len() == n && xu.len() == n && gl.len() == m && gu.len() == m && x0.len() == n);
    // SAFETY: the bound arrays have n and m entries; IPOPT copies them.
    let prob = unsafe {
        CreateIpoptProblem(
            n as Index,
            xl.as_mut_ptr(),
            xu.as_mut_ptr(),
            m as Index,
            gl.as_mut_ptr(),
            gu.as_mut_ptr(),
            nele_jac as Index,
            nele_hess as Index,
            0,
            eval_f,
            eval_g,
            eval_grad_f,
            eval_jac_g,
            eval_h,
        )
    };
    if prob.is_null() {
        return None;
    }
    let mut all = Vec::new();
    if nele_hess == 0 {
        all.push(Opt::Str("hessian_approximation", "limited-memory"));
    }
    all.extend_from_slice(options);
    for o in &all {
        let ok = match o {
            Opt::Num(k, v) => {
                let k = CString::new(*k).ok()?;
                // SAFETY: valid problem and NUL-terminated strings; IPOPT copies them.
                unsafe { AddIpoptNumOption(prob, k.as_ptr() as *mut i8, *v) }
            }
            Opt::Int(k, v) => {
                let k = CString::new(*k).ok()?;
                // SAFETY: as above.
                unsafe { AddIpoptIntOption(prob, k.as_ptr() as *mut i8, *v) }
            }
            Opt::Str(k, v) => {
                let (k, v) = (CString::new(*k).ok()?, CString::new(*v).ok()?);
                // SAFETY: as above.
                unsafe { AddIpoptStrOption(prob, k.as_ptr() as *mut i8, v.as_ptr() as *mut i8) }
            }
        };
        debug_assert!(ok != 0, "IPOPT refused option {o:?}");
    }
    // SAFETY: valid problem.
    unsafe { SetIntermediateCallback(prob, intermediate) };
    let mut x = x0.to_vec();
    let mut g = vec![0.0; m];
    let mut obj = 0.0;
    let mut c = Ctx { nlp, iterations: 0 };
    // SAFETY: x has n entries, g m; the multiplier outputs may be null; the
    // user data is `c`, alive for the whole call.
    let status = unsafe {
        IpoptSolve(
            prob,
            x.as_mut_ptr(),
            g.as_mut_ptr(),
            &mut obj,
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            &mut c as *mut Ctx as *mut c_void,
        )
    };
    // SAFETY: created above, freed once.
    unsafe { FreeIpoptProblem(prob) };
    Some(Solution {
        x,
        objective: obj,
        status: Status(status),
        iterations: c.iterations,
    })
}
