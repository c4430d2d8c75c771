//! Heat conduction in a solid: particles do not move, so the SPH conduction operator is assembled
//! once into a sparse matrix and the scene needs nothing else (no density, pressure or
//! neighbour rebuilds):
//!
//! dT/dt = A·T + b,
//!
//! over the inner particles, with wall ghosts and fixed boundary particles folded into A and b.
//! Time marching is explicit Euler at a step derived from A's Gershgorin bound; a steady state can
//! instead be solved directly (preconditioned conjugate gradient on −A·T = b, which is the same
//! discrete system: the converged march and the direct solve agree to the solver tolerance).

use super::boundary::antisymmetric_ghosts::Ghost;
use super::checkpoint::SchemeState;
use super::kernel::{Dim, KernelKind};
use super::neighbours::{CellGrid, NeighbourList, Periodicity};
use super::physics::cleary1999_conduction as cond;
use super::runner::{Scheme, Stepping};
use super::snapshot::{Field, ParticleKind, Snapshot};
use crate::with_kernel;
use rayon::prelude::*;

/// Which SPH conduction operator (see [`cond`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConductionForm {
    Brookshaw,
    ClearyMonaghan,
}

/// A boundary particle held at a fixed temperature (the seed's wall particles).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedParticle {
    pub x: f64,
    pub y: f64,
    /// Volume (area per unit depth), m².
    pub volume: f64,
    /// Temperature, °C.
    pub temperature: f64,
    /// Conductivity, W/(m·K).
    pub conductivity: f64,
}

/// Everything the heat scene needs, as plain arrays. Units SI, temperatures °C.
#[derive(Debug, Clone)]
pub struct HeatSetup {
    /// Inner (unknown-temperature) particles: positions, m; `z` is empty in a 2D scene.
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    /// Volumes, m² per unit depth in 2D, m³ in 3D.
    pub volume: Vec<f64>,
    /// Density ρ, kg/m³.
    pub density: Vec<f64>,
    /// Specific heat c, J/(kg·K).
    pub specific_heat: Vec<f64>,
    /// Conductivity k, W/(m·K).
    pub conductivity: Vec<f64>,
    /// Initial temperature, °C.
    pub temperature: Vec<f64>,
    /// Mirror ghosts (antisymmetric walls).
    pub ghosts: Vec<Ghost>,
    /// Fixed-temperature boundary particles (seed walls).
    pub fixed: Vec<FixedParticle>,
    pub kernel: KernelKind,
    /// Smoothing length, m.
    pub h: f64,
    pub form: ConductionForm,
    /// Length scale L of the dimensionless residual, m.
    pub length_scale: f64,
    /// Temperature scale ΔT of the residual, K (> 0).
    pub temperature_scale: f64,
}

/// Errors building the heat scene.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum HeatError {
    #[error("array {0} has {1} entries, expected {2}")]
    Length(&'static str, usize, usize),
    #[error("no inner particles")]
    Empty,
    #[error("particle {0}: {1} must be > 0")]
    NonPositive(usize, &'static str),
    #[error("fixed-temperature particles are 2D only (use mirror ghosts in 3D)")]
    FixedIn3d,
}

/// One assembled operator row: merged off-diagonal (column, coefficient) pairs, diagonal, source.
type Row = (Vec<(u32, f64)>, f64, f64);

/// The assembled scene: dT/dt = diag⊙T + offdiag·T + b.
#[derive(Debug, Clone)]
pub struct HeatProblem {
    setup: HeatSetup,
    /// Row-wise off-diagonal entries (1/s), CSR over inner particles.
    row_start: Vec<u32>,
    cols: Vec<u32>,
    vals: Vec<f64>,
    /// Diagonal (1/s, ≤ 0).
    diag: Vec<f64>,
    /// Constant source from fixed walls (K/s).
    b: Vec<f64>,
    /// Current temperatures, °C.
    t: Vec<f64>,
    /// dT/dt at the current state, K/s.
    rate: Vec<f64>,
    /// Largest stable explicit-Euler step, s (2 / Gershgorin bound of A).
    dt_stable: f64,
    dt_factor: f64,
    /// Scale turning max|dT/dt| into the dimensionless residual: L²/(α ΔT), s/K.
    residual_scale: f64,
    /// Whether diag(ρcV)·(−A) is symmetric, so conjugate gradient applies.
    symmetric: bool,
    /// The last residual, as the slice the shared runner borrows.
    last_residual: [f64; 1],
}

impl HeatProblem {
    /// Assembles the conduction operator. `dt_factor` is the fraction of the stability limit each
    /// explicit step takes.
    pub fn new(setup: HeatSetup, dt_factor: f64) -> Result<Self, HeatError> {
        let n = setup.x.len();
        if n == 0 {
            return Err(HeatError::Empty);
        }
        let three_d = !setup.z.is_empty();
        if three_d && !setup.fixed.is_empty() {
            return Err(HeatError::FixedIn3d);
        }
        for (name, len) in [
            ("y", setup.y.len()),
            ("z", if three_d { setup.z.len() } else { n }),
            ("volume", setup.volume.len()),
            ("density", setup.density.len()),
            ("specific_heat", setup.specific_heat.len()),
            ("conductivity", setup.conductivity.len()),
            ("temperature", setup.temperature.len()),
        ] {
            if len != n {
                return Err(HeatError::Length(name, len, n));
            }
        }
        for i in 0..n {
            for (name, v) in [
                ("volume", setup.volume[i]),
                ("density", setup.density[i]),
                ("specific_heat", setup.specific_heat[i]),
                ("conductivity", setup.conductivity[i]),
            ] {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(HeatError::NonPositive(i, name));
                }
            }
        }
        // All points: inner, then ghosts, then fixed particles.
        let ng = setup.ghosts.len();
        let mut px = setup.x.clone();
        let mut py = setup.y.clone();
        px.extend(setup.ghosts.iter().map(|g| g.x));
        py.extend(setup.ghosts.iter().map(|g| g.y));
        px.extend(setup.fixed.iter().map(|f| f.x));
        py.extend(setup.fixed.iter().map(|f| f.y));
        // z of every point in 3D; in 2D all zero, which adds an exact 0 to every r².
        let pz: Vec<f64> = if three_d {
            let mut z = setup.z.clone();
            z.extend(setup.ghosts.iter().map(|g| g.z));
            z
        } else {
            vec![0.0; px.len()]
        };

        let mut nl = NeighbourList::default();
        let radius = setup.kernel.support() * setup.h;
        let dim = if three_d { Dim::Three } else { Dim::Two };
        if three_d {
            CellGrid::<3>::new().build_split_in(
                [&px, &py, &pz],
                radius,
                [None; 3],
                px.len(),
                &mut nl,
            );
        } else {
            CellGrid::new().build(&px, &py, radius, &Periodicity::NONE, &mut nl);
        }

        let s = &setup;
        // Per inner row: (column, coefficient) pairs merged by column, plus diag and b.
        let rows: Vec<Row> = with_kernel!(s.kernel, s.h, dim, |k| {
            (0..n)
                .into_par_iter()
                .map(|a| {
                    let mut entries: Vec<(u32, f64)> = Vec::new();
                    let (mut diag, mut b) = (0.0, 0.0);
                    // The particles sit on a lattice of spacing V^(1/d): its moment correction
                    // (the same number on every row of a uniform lattice, so symmetry holds).
                    let spacing = if three_d {
                        s.volume[a].cbrt()
                    } else {
                        s.volume[a].sqrt()
                    };
                    let lattice = cond::lattice_correction(&k, spacing, three_d);
                    for &j in nl.of(a) {
                        let j = j as usize;
                        if j >= n + ng && a >= n {
                            continue;
                        }
                        let (dx, dy, dz) = (px[a] - px[j], py[a] - py[j], pz[a] - pz[j]);
                        let r = (dx * dx + dy * dy + dz * dz).sqrt();
                        let f = cond::pair_factor(&k, r);
                        // Properties of the neighbour (ghosts carry their source's).
                        let (vb, kb) = if j < n {
                            (s.volume[j], s.conductivity[j])
                        } else if j < n + ng {
                            let src = s.ghosts[j - n].source as usize;
                            (s.volume[src], s.conductivity[src])
                        } else {
                            let fp = &s.fixed[j - n - ng];
                            (fp.volume, fp.conductivity)
                        };
                        let c = match s.form {
                            ConductionForm::Brookshaw => cond::brookshaw(
                                s.conductivity[a] / (s.density[a] * s.specific_heat[a]),
                                vb,
                                f,
                            ),
                            ConductionForm::ClearyMonaghan => cond::cleary_monaghan(
                                s.density[a],
                                s.specific_heat[a],
                                s.conductivity[a],
                                kb,
                                vb,
                                f,
                            ),
                        };
                        let c = c * lattice;
                        // c·(T_j − T_a), with T_j expressed in the unknowns.
                        diag -= c;
                        if j < n {
                            entries.push((j as u32, c));
                        } else if j < n + ng {
                            let g = &s.ghosts[j - n];
                            b += c * g.alpha;
                            if g.source as usize == a {
                                diag += c * g.beta;
                            } else {
                                entries.push((g.source, c * g.beta));
                            }
                        } else {
                            b += c * s.fixed[j - n - ng].temperature;
                        }
                    }
                    entries.sort_by_key(|e| e.0);
                    let mut merged: Vec<(u32, f64)> = Vec::with_capacity(entries.len());
                    for (col, v) in entries {
                        match merged.last_mut() {
                            Some(last) if last.0 == col => last.1 += v,
                            _ => merged.push((col, v)),
                        }
                    }
                    (merged, diag, b)
                })
                .collect()
        });

        let mut row_start = Vec::with_capacity(n + 1);
        row_start.push(0u32);
        let (mut cols, mut vals) = (Vec::new(), Vec::new());
        let (mut diag, mut b) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut gersh = 0.0f64;
        for (entries, d, bb) in rows {
            let off: f64 = entries.iter().map(|e| e.1.abs()).sum();
            gersh = gersh.max(d.abs() + off);
            for (c, v) in entries {
                cols.push(c);
                vals.push(v);
            }
            row_start.push(cols.len() as u32);
            diag.push(d);
            b.push(bb);
        }
        // Symmetry of the energy-weighted operator diag(ρcV)·A (see module docs).
        let w: Vec<f64> = (0..n)
            .map(|i| setup.density[i] * setup.specific_heat[i] * setup.volume[i])
            .collect();
        let mut max_entry = 0.0f64;
        let mut max_asym = 0.0f64;
        let lookup = |row: usize, col: u32| -> f64 {
            let (s0, s1) = (row_start[row] as usize, row_start[row + 1] as usize);
            match cols[s0..s1].binary_search(&col) {
                Ok(p) => vals[s0 + p],
                Err(_) => 0.0,
            }
        };
        for a in 0..n {
            for p in row_start[a] as usize..row_start[a + 1] as usize {
                let col = cols[p] as usize;
                let kab = w[a] * vals[p];
                let kba = w[col] * lookup(col, a as u32);
                max_entry = max_entry.max(kab.abs());
                max_asym = max_asym.max((kab - kba).abs());
            }
        }
        let symmetric = max_asym <= 1e-10 * max_entry;

        let alpha_ref = (0..n)
            .map(|i| setup.conductivity[i] / (setup.density[i] * setup.specific_heat[i]))
            .fold(0.0f64, f64::max);
        let residual_scale =
            setup.length_scale * setup.length_scale / (alpha_ref * setup.temperature_scale);
        let t = setup.temperature.clone();
        let mut p = Self {
            setup,
            row_start,
            cols,
            vals,
            diag,
            b,
            rate: vec![0.0; t.len()],
            t,
            dt_stable: 2.0 / gersh,
            dt_factor,
            residual_scale,
            symmetric,
            last_residual: [f64::NAN],
        };
        p.update_rate();
        Ok(p)
    }

    /// Number of inner particles.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Number of ghost plus fixed boundary particles.
    pub fn boundary_len(&self) -> usize {
        self.setup.ghosts.len() + self.setup.fixed.len()
    }

    /// Largest stable explicit step, s.
    pub fn dt_stable(&self) -> f64 {
        self.dt_stable
    }

    /// The step each explicit step takes, s.
    pub fn dt(&self) -> f64 {
        self.dt_factor * self.dt_stable
    }

    /// Whether the direct (conjugate gradient) steady solver applies.
    pub fn is_symmetric(&self) -> bool {
        self.symmetric
    }

    /// Temperatures of the inner particles, °C.
    pub fn temperatures(&self) -> &[f64] {
        &self.t
    }

    /// max|dT/dt|·L²/(α ΔT): dimensionless steady-state residual of the current state.
    pub fn residual(&self) -> f64 {
        self.rate.iter().fold(0.0f64, |m, r| m.max(r.abs())) * self.residual_scale
    }

    /// y = A·x + b·beta.
    fn apply(&self, x: &[f64], beta: f64, y: &mut [f64]) {
        y.par_iter_mut().enumerate().for_each(|(a, ya)| {
            let (s0, s1) = (self.row_start[a] as usize, self.row_start[a + 1] as usize);
            let mut acc = self.diag[a] * x[a] + beta * self.b[a];
            for p in s0..s1 {
                acc += self.vals[p] * x[self.cols[p] as usize];
            }
            *ya = acc;
        });
    }

    fn update_rate(&mut self) {
        let mut rate = std::mem::take(&mut self.rate);
        self.apply(&self.t, 1.0, &mut rate);
        self.rate = rate;
    }

    /// The steady solve of this scene as a scheme for the runner ([`SteadySolve`]).
    pub fn steady_solve(&mut self) -> SteadySolve<'_> {
        SteadySolve::new(self)
    }
}

/// The steady system −A·T = b solved by Jacobi-preconditioned conjugate gradient on the
/// energy-weighted (symmetric positive definite) form K = −diag(w)·A, f = diag(w)·b with
/// w = ρ c V (J/K), driven by the runner as an iterating scheme ([`Stepping::Iterate`]): each
/// step is one iteration, and its residual is the same dimensionless max|dT/dt|·L²/(α ΔT)
/// measure the march reports ([`HeatProblem::residual`]). Only for a symmetric operator
/// ([`HeatProblem::is_symmetric`]).
pub struct SteadySolve<'a> {
    p: &'a mut HeatProblem,
    w: Vec<f64>,
    /// r = f − K·T = w ⊙ (A·T + b), the preconditioned z = M⁻¹r, the search direction p,
    /// K·p, and the Jacobi inverse M⁻¹ = 1/(−w ⊙ diag A).
    r: Vec<f64>,
    z: Vec<f64>,
    dir: Vec<f64>,
    kp: Vec<f64>,
    minv: Vec<f64>,
    rz: f64,
    residual: [f64; 1],
}

impl<'a> SteadySolve<'a> {
    fn new(p: &'a mut HeatProblem) -> Self {
        let n = p.len();
        let w: Vec<f64> = (0..n)
            .map(|i| p.setup.density[i] * p.setup.specific_heat[i] * p.setup.volume[i])
            .collect();
        let r: Vec<f64> = (0..n).map(|i| w[i] * p.rate[i]).collect();
        let minv: Vec<f64> = (0..n).map(|i| 1.0 / (-w[i] * p.diag[i])).collect();
        let z: Vec<f64> = (0..n).map(|i| minv[i] * r[i]).collect();
        let rz = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let residual = [p.residual()];
        Self {
            dir: z.clone(),
            kp: vec![0.0; n],
            p,
            w,
            r,
            z,
            minv,
            rz,
            residual,
        }
    }
}

impl Scheme for SteadySolve<'_> {
    fn stable_dt(&mut self) -> (f64, &'static str) {
        (0.0, "steady")
    }

    fn stepping(&self) -> Stepping {
        Stepping::Iterate
    }

    /// One conjugate-gradient iteration (`dt` is ignored).
    fn advance(&mut self, _dt: f64) -> Result<(), String> {
        if self.rz == 0.0 {
            // r = 0: the state is the discrete steady state already; nothing to move.
            return Ok(());
        }
        // kp = K·p = −w ⊙ (A·p)
        self.p.apply(&self.dir, 0.0, &mut self.kp);
        self.kp
            .iter_mut()
            .zip(&self.w)
            .for_each(|(v, wi)| *v *= -wi);
        let pkp: f64 = self.dir.iter().zip(&self.kp).map(|(a, b)| a * b).sum();
        if pkp.is_nan() || pkp <= 0.0 {
            return Err(format!(
                "conjugate gradient broke down (pᵀKp = {pkp:e}; operator not positive definite)"
            ));
        }
        let alpha = self.rz / pkp;
        self.p
            .t
            .iter_mut()
            .zip(&self.dir)
            .for_each(|(t, pi)| *t += alpha * pi);
        self.r
            .iter_mut()
            .zip(&self.kp)
            .for_each(|(ri, a)| *ri -= alpha * a);
        self.z
            .iter_mut()
            .zip(self.r.iter().zip(&self.minv))
            .for_each(|(zi, (ri, mi))| *zi = ri * mi);
        let rz_new: f64 = self.r.iter().zip(&self.z).map(|(a, b)| a * b).sum();
        let beta = rz_new / self.rz;
        self.rz = rz_new;
        self.dir
            .iter_mut()
            .zip(&self.z)
            .for_each(|(pi, zi)| *pi = zi + beta * *pi);
        // The residual reported per iteration is the max|dT/dt| measure of the recursive
        // r = w ⊙ rate; `finish` recomputes the rates from the state itself.
        self.p
            .rate
            .iter_mut()
            .zip(self.r.iter().zip(&self.w))
            .for_each(|(q, (ri, wi))| *q = ri / wi);
        Ok(())
    }

    fn residuals(&mut self) -> &[f64] {
        self.residual = [self.p.residual()];
        &self.residual
    }

    fn snapshot(&self) -> Snapshot {
        Scheme::snapshot(&*self.p)
    }

    /// The recursive residual drifts from the true one: the final rates are A·T + b exactly.
    fn finish(&mut self) -> Option<f64> {
        self.p.update_rate();
        Some(self.p.residual())
    }
}

/// A marched heat scene's state between steps, for checkpoints: the temperatures (°C) and
/// their rates (K/s); the operator is rebuilt from the case.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeatState {
    t: Vec<f64>,
    rate: Vec<f64>,
}

impl HeatProblem {
    /// A copy of the marched state.
    pub fn save_state(&self) -> HeatState {
        HeatState {
            t: self.t.clone(),
            rate: self.rate.clone(),
        }
    }

    /// Puts back a state saved by [`HeatProblem::save_state`] for the same case; unchanged
    /// (and `Err`) when the particle counts differ.
    pub fn restore_state(&mut self, s: HeatState) -> Result<(), String> {
        let n = self.t.len();
        if s.t.len() != n || s.rate.len() != n {
            return Err(format!(
                "the checkpoint holds {} temperatures and {} rates, the scene has {n} particles",
                s.t.len(),
                s.rate.len()
            ));
        }
        self.t = s.t;
        self.rate = s.rate;
        Ok(())
    }
}

impl Scheme for HeatProblem {
    fn stable_dt(&mut self) -> (f64, &'static str) {
        (self.dt(), "conduction")
    }

    /// Explicit Euler: T ← T + Δt·(A·T + b). The rate is kept for the residual.
    fn advance(&mut self, dt: f64) -> Result<(), String> {
        self.t
            .par_iter_mut()
            .zip(self.rate.par_iter())
            .for_each(|(t, r)| *t += dt * r);
        self.update_rate();
        if let Some(i) = self.t.iter().position(|t| !t.is_finite()) {
            return Err(format!(
                "temperature of particle {i} at ({}, {}) is {}",
                self.setup.x[i], self.setup.y[i], self.t[i]
            ));
        }
        Ok(())
    }

    fn residuals(&mut self) -> &[f64] {
        self.last_residual = [self.residual()];
        &self.last_residual
    }

    fn save_state(&self) -> Option<SchemeState> {
        Some(SchemeState::Heat(HeatProblem::save_state(self)))
    }

    fn restore_state(&mut self, state: SchemeState) -> Result<(), String> {
        match state {
            SchemeState::Heat(s) => HeatProblem::restore_state(self, s),
            other => Err(format!(
                "a heat scene cannot continue a {} checkpoint",
                other.kind()
            )),
        }
    }

    fn snapshot(&self) -> Snapshot {
        let s = &self.setup;
        let n = self.len();
        let nb = self.boundary_len();
        let mut x = Vec::with_capacity(n + nb);
        let mut y = Vec::with_capacity(n + nb);
        let mut t = Vec::with_capacity(n + nb);
        let mut kind = Vec::with_capacity(n + nb);
        x.extend_from_slice(&s.x);
        y.extend_from_slice(&s.y);
        t.extend_from_slice(&self.t);
        kind.resize(n, ParticleKind::Fluid);
        for g in &s.ghosts {
            x.push(g.x);
            y.push(g.y);
            t.push(g.alpha + g.beta * self.t[g.source as usize]);
            kind.push(ParticleKind::Boundary);
        }
        for f in &s.fixed {
            x.push(f.x);
            y.push(f.y);
            t.push(f.temperature);
            kind.push(ParticleKind::Boundary);
        }
        // 3D scenes have no fixed particles (HeatError::FixedIn3d).
        let z = if s.z.is_empty() {
            Vec::new()
        } else {
            s.z.iter()
                .copied()
                .chain(s.ghosts.iter().map(|g| g.z))
                .collect()
        };
        Snapshot {
            step: 0,
            time: 0.0,
            x,
            y,
            z,
            kind,
            fields: vec![Field::new("T", "degC", t)],
        }
    }
}
