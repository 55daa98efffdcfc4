//! The mean-value engine as a plain Rust type (SPEC 3.6, E1-E11, E14).

use std::f64::consts::PI;

use plant_core::units::RPM_PER_RAD_S;
use plant_core::{ParamError, Table1D, Table2D};

use crate::friction::Friction;
use crate::params::EngineParams;

/// Carbon balance factor CO2/C, - (44.01 / 12.011).
const CO2_PER_C: f64 = 44.01 / 12.011;
/// Relative tolerance of the manifold solver (on the Newton step or the bracket width).
const TOL_REL: f64 = 1e-10;
/// Reference start pressure of the manifold before the first update, Pa.
pub const START_PRESSURE_PA: f64 = 101_325.0;
/// Reference start intake temperature before the first update, K.
pub const START_TEMPERATURE_K: f64 = 298.15;

/// Everything the engine puts on the bus in one step (SI: Nm, Pa, kg/s, kg, W).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EngineOutputs {
    /// Shaft torque, Nm, positive driving: T_b fuelled (E7), -T_f unfuelled (E9), 0 at rest
    /// (the static friction at rest is applied by the shaft from `friction_torque`).
    pub torque: f64,
    /// Torque the ECM reports (E14), Nm: T_b at the present air flow if the previous step was
    /// fuelled, else -T_f(N) (also at N = 0).
    pub reported_torque: f64,
    /// Friction torque T_f(N) >= 0 from the Heywood formula (E8), Nm, also at N = 0.
    pub friction_torque: f64,
    /// Intake manifold pressure (state), Pa.
    pub manifold_pressure: f64,
    /// Air flow into the cylinders (E4), kg/s, >= 0.
    pub air_mass_flow: f64,
    /// Fuel mass flow (E10, times `ext.fuel_scale`), kg/s.
    pub fuel_rate: f64,
    /// Fuel used since the start (state), kg.
    pub fuel_used: f64,
    /// Fuel power = fuel rate x LHV, W.
    pub fuel_power: f64,
    /// Engine-out CO2 (E11), kg/s.
    pub co2_rate: f64,
    /// Engine-out CO, kg/s.
    pub co_rate: f64,
    /// Engine-out HC, kg/s.
    pub hc_rate: f64,
    /// Engine-out NOx, kg/s.
    pub nox_rate: f64,
}

/// The inputs of one engine step (SI, throttle in %).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineInputs {
    /// Throttle command, % (0..100).
    pub throttle_pct: f64,
    /// Fuelling decision of the ECM.
    pub fuel_on: bool,
    /// Engine (shaft) speed, rad/s.
    pub speed_rad_s: f64,
    /// Ambient temperature, K.
    pub ambient_temp_k: f64,
    /// Ambient pressure, Pa.
    pub ambient_pressure_pa: f64,
}

impl Default for EngineInputs {
    /// Closed throttle, no fuel, at rest, in the reference ambient ([`START_TEMPERATURE_K`],
    /// [`START_PRESSURE_PA`]).
    fn default() -> Self {
        EngineInputs {
            throttle_pct: 0.0,
            fuel_on: false,
            speed_rad_s: 0.0,
            ambient_temp_k: START_TEMPERATURE_K,
            ambient_pressure_pa: START_PRESSURE_PA,
        }
    }
}

/// Cumulative engine-out emissions since the start, kg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EmissionTotals {
    /// CO2, kg.
    pub co2: f64,
    /// CO, kg.
    pub co: f64,
    /// HC, kg.
    pub hc: f64,
    /// NOx, kg.
    pub nox: f64,
}

/// Clamped locate on a strictly increasing axis (same rule as plant-core's tables).
#[inline(always)]
fn locate(xs: &[f64], x: f64) -> (usize, f64, bool) {
    let n = xs.len();
    if n < 2 || x <= xs[0] {
        return (0, 0.0, false);
    }
    if x >= xs[n - 1] {
        return (n - 2, 1.0, false);
    }
    let i = xs.partition_point(|&v| v <= x) - 1;
    (i, (x - xs[i]) / (xs[i + 1] - xs[i]), true)
}

/// A 2-D table cut at a fixed first-axis value: z(y) with its slope dz/dy (bilinear rule,
/// clamped, slope 0 outside the second axis).
struct Row<'a> {
    t: &'a Table2D,
    i: usize,
    i1: usize,
    wx: f64,
}

impl<'a> Row<'a> {
    #[inline]
    fn new(t: &'a Table2D, x: f64) -> Self {
        let (i, wx, _) = locate(t.x(), x);
        let i1 = if t.x().len() > 1 { i + 1 } else { i };
        Row { t, i, i1, wx }
    }
    #[inline]
    fn eval(&self, y: f64) -> (f64, f64) {
        let ys = self.t.y();
        let ny = ys.len();
        let z = self.t.values();
        let (j, wy, inside) = locate(ys, y);
        let j1 = if ny > 1 { j + 1 } else { j };
        let a0 = z[self.i * ny + j];
        let a1 = z[self.i * ny + j1];
        let b0 = z[self.i1 * ny + j];
        let b1 = z[self.i1 * ny + j1];
        let c0 = a0 + self.wx * (b0 - a0);
        let c1 = a1 + self.wx * (b1 - a1);
        let v = c0 + wy * (c1 - c0);
        let d = if inside {
            (c1 - c0) / (ys[j1] - ys[j])
        } else {
            0.0
        };
        (v, d)
    }
}

/// Upstream and throttle conditions held through one manifold step.
#[derive(Debug, Clone, Copy)]
struct StepConditions {
    /// rad/s.
    w: f64,
    /// rpm.
    n: f64,
    /// Upstream pressure, Pa.
    p_up: f64,
    /// Upstream (= intake) temperature, K.
    t_up: f64,
    /// Cd A_eff p_up / sqrt(R T_up), kg/s per unit Psi.
    c_t: f64,
    /// (w / 4 pi) V_d / (R T_i), kg/s per Pa per unit VE.
    c_i: f64,
}

/// The mean-value engine (SPEC 3.6): backward-Euler intake manifold, speed-density air flow,
/// torque from the brake-torque map, fuel and emission maps, Heywood friction.
///
/// Units at this API: speeds rad/s, pressures Pa, temperatures K, throttle %, torque Nm,
/// flows kg/s. Sign: torque positive when the engine drives the shaft.
///
/// Initial state: `p_map` = [`START_PRESSURE_PA`] until the first [`update`](Engine::update),
/// which first sets `p_map` to the ambient pressure it is given (engine stopped: `p_map =
/// p_amb`, SPEC 2) unless [`set_manifold_pressure`](Engine::set_manifold_pressure) was called.
#[derive(Debug, Clone)]
pub struct Engine {
    params: EngineParams,
    map_only: bool,
    // constants
    vd: f64,
    cylinders: f64,
    k: f64,
    r: f64,
    /// Cd * pi/4 * bore^2, m2.
    cd_area: f64,
    v_man: f64,
    pr_crit: f64,
    psi_choked: f64,
    /// 2k/(k-1).
    psi_c: f64,
    e1: f64,
    e2: f64,
    inv_k: f64,
    friction: Friction,
    afr: f64,
    lhv: f64,
    w_c: f64,
    fuel_scale: f64,
    boost_rise: f64,
    tau_map: f64,
    // tables (placeholders in map-only mode)
    area: Table1D,
    ve: Table2D,
    bt: Table2D,
    pr: Option<Table2D>,
    emis: Option<[Table2D; 4]>,
    // state
    p_map: f64,
    t_intake: f64,
    p_amb_state: f64,
    load_state: f64,
    fuelled_prev: bool,
    fuel_used: f64,
    totals: EmissionTotals,
    initialized: bool,
    last_evals: u32,
}

impl Engine {
    /// Builds and validates the model (see [`EngineParams::validate`]).
    pub fn new(params: EngineParams) -> Result<Self, ParamError> {
        params.validate()?;
        let map_only = params.map_only.is_some();
        let (k, r, cd_area, v_man, area) = match (&params.intake, map_only) {
            (Some(i), false) => (
                i.heat_capacity_ratio,
                i.gas_constant_J_per_kg_K,
                i.throttle_discharge_coefficient * PI / 4.0 * i.throttle_bore_m * i.throttle_bore_m,
                i.manifold_volume_m3 * params.ext.manifold_volume_scale,
                i.throttle_area_fraction.clone(),
            ),
            _ => (1.4, 287.05, 0.0, 1.0, Table1D::constant(0.0)),
        };
        let ve = if map_only {
            None
        } else {
            params.volumetric_efficiency.clone()
        };
        let bt = if map_only {
            None
        } else {
            params.brake_torque.clone()
        };
        let pr = if map_only {
            None
        } else {
            params.boost.as_ref().map(|b| b.pressure_ratio.clone())
        };
        let boost_rise = params
            .boost
            .as_ref()
            .map_or(0.0, |b| b.charge_air_temp_rise_K_per_unit_pr);
        let emis = params
            .emissions
            .as_ref()
            .map(|e| [e.co2.clone(), e.co.clone(), e.hc.clone(), e.nox.clone()]);
        let pr_crit = (2.0 / (k + 1.0)).powf(k / (k - 1.0));
        let psi_choked = k.sqrt() * (2.0 / (k + 1.0)).powf((k + 1.0) / (2.0 * (k - 1.0)));
        Ok(Engine {
            map_only,
            vd: params.displacement_m3,
            cylinders: params.cylinders as f64,
            k,
            r,
            cd_area,
            v_man,
            pr_crit,
            psi_choked,
            psi_c: 2.0 * k / (k - 1.0),
            e1: 2.0 / k,
            e2: (k + 1.0) / k,
            inv_k: 1.0 / k,
            friction: Friction::new(&params.friction, params.displacement_m3),
            afr: params.fuel.stoichiometric_afr,
            lhv: params.fuel.lower_heating_value_J_per_kg,
            w_c: params.fuel.carbon_mass_fraction,
            fuel_scale: params.ext.fuel_scale,
            boost_rise,
            tau_map: params
                .map_only
                .as_ref()
                .map_or(0.0, |m| m.torque_time_constant_s),
            area,
            ve: ve.unwrap_or_else(|| Table2D::constant(1.0)),
            bt: bt.unwrap_or_else(|| Table2D::constant(0.0)),
            pr,
            emis,
            p_map: START_PRESSURE_PA,
            t_intake: START_TEMPERATURE_K,
            p_amb_state: START_PRESSURE_PA,
            load_state: 0.0,
            fuelled_prev: false,
            fuel_used: 0.0,
            totals: EmissionTotals::default(),
            initialized: false,
            last_evals: 0,
            params,
        })
    }

    /// Builds from JSON parameters (path-named errors).
    pub fn from_json(v: &serde_json::Value) -> Result<Self, ParamError> {
        Engine::new(EngineParams::from_value(v)?)
    }

    /// The parameters.
    pub fn params(&self) -> &EngineParams {
        &self.params
    }

    /// True in map-only mode (see [`crate::params::MapOnlyParams`]).
    pub fn is_map_only(&self) -> bool {
        self.map_only
    }

    // ----- state access -------------------------------------------------------------------

    /// Manifold pressure (state), Pa.
    pub fn manifold_pressure(&self) -> f64 {
        self.p_map
    }
    /// Sets the manifold pressure, Pa (e.g. a steady start); disables the lazy
    /// initialisation to ambient in the first update.
    pub fn set_manifold_pressure(&mut self, p_pa: f64) {
        self.p_map = p_pa;
        self.initialized = true;
    }
    /// Intake temperature state T_i (T_up of the last update), K.
    pub fn intake_temperature(&self) -> f64 {
        self.t_intake
    }
    /// Sets the intake temperature state, K.
    pub fn set_intake_temperature(&mut self, t_k: f64) {
        self.t_intake = t_k;
    }
    /// Map-only mode: the load-fraction state 0..1.
    pub fn load_fraction(&self) -> f64 {
        self.load_state
    }
    /// Map-only mode: sets the load-fraction state (clamped to 0..1).
    pub fn set_load_fraction(&mut self, x: f64) {
        self.load_state = x.clamp(0.0, 1.0);
        self.initialized = true;
    }
    /// Whether the previous step was fuelled (E14 state).
    pub fn fuelled_prev(&self) -> bool {
        self.fuelled_prev
    }
    /// Sets the E14 fuelling state.
    pub fn set_fuelled_prev(&mut self, fuelled: bool) {
        self.fuelled_prev = fuelled;
    }
    /// Fuel used, kg.
    pub fn fuel_used(&self) -> f64 {
        self.fuel_used
    }
    /// Cumulative engine-out emissions, kg.
    pub fn emission_totals(&self) -> EmissionTotals {
        self.totals
    }
    /// Residual evaluations of the last backward-Euler manifold solve (diagnostics).
    pub fn last_solver_evaluations(&self) -> u32 {
        self.last_evals
    }

    // ----- equations ----------------------------------------------------------------------

    /// Friction torque T_f(N) >= 0 of the Heywood formula (E8, [`crate::friction`]), Nm, at
    /// `speed_rad_s` (negative speeds are taken as 0).
    #[inline]
    pub fn friction_torque(&self, speed_rad_s: f64) -> f64 {
        self.friction.torque(speed_rad_s * RPM_PER_RAD_S)
    }

    /// The engine's (E8) friction, for controllers that share it.
    pub fn friction(&self) -> &Friction {
        &self.friction
    }

    /// Steady WOT torque map (c), Nm, at `speed_rad_s`.
    #[inline]
    pub fn wot_torque(&self, speed_rad_s: f64) -> f64 {
        self.params.wot_torque.eval(speed_rad_s * RPM_PER_RAD_S)
    }

    /// Compressible-flow function Psi(Pr) of (E3) and dPsi/dPr; Psi(>= 1) = 0 (no reverse
    /// flow), choked constant below Pr_crit. Pr^(2/k) and Pr^((k+1)/k) from one ln and one exp.
    #[inline]
    pub fn psi(&self, pr: f64) -> (f64, f64) {
        if pr >= 1.0 {
            return (0.0, 0.0);
        }
        if pr <= self.pr_crit {
            return (self.psi_choked, 0.0);
        }
        // Pr^(1/k) from one ln and one exp: Pr^(2/k) = t^2, Pr^((k+1)/k) = Pr t
        let t = (pr.ln() * self.inv_k).exp();
        let a = t * t;
        let b = pr * t;
        let s = self.psi_c * (a - b);
        if s <= 0.0 {
            return (0.0, 0.0);
        }
        let psi = s.sqrt();
        let d = self.psi_c * (self.e1 * a - self.e2 * b) / (pr * 2.0 * psi);
        (psi, d)
    }

    /// Upstream pressure (Pa) and temperature (K) of (E1): ambient for the naturally aspirated
    /// engine; `PR(N, throttle)` boost for the turbo engine.
    #[inline]
    pub fn upstream(
        &self,
        speed_rad_s: f64,
        throttle_pct: f64,
        ambient_k: f64,
        ambient_pa: f64,
    ) -> (f64, f64) {
        match &self.pr {
            Some(t) => {
                let pr = t.eval(speed_rad_s * RPM_PER_RAD_S, throttle_pct);
                (pr * ambient_pa, ambient_k + self.boost_rise * (pr - 1.0))
            }
            None => (ambient_pa, ambient_k),
        }
    }

    #[inline]
    fn conditions(
        &self,
        speed_rad_s: f64,
        throttle_pct: f64,
        ambient_k: f64,
        ambient_pa: f64,
    ) -> StepConditions {
        let w = speed_rad_s.max(0.0);
        let (p_up, t_up) = self.upstream(w, throttle_pct, ambient_k, ambient_pa);
        let a_eff = self.cd_area * self.area.eval(throttle_pct);
        StepConditions {
            w,
            n: w * RPM_PER_RAD_S,
            p_up,
            t_up,
            c_t: a_eff * p_up / (self.r * t_up).sqrt(),
            c_i: w / (4.0 * PI) * self.vd / (self.r * t_up),
        }
    }

    /// Throttle mass flow (E2-E3), kg/s, >= 0.
    pub fn throttle_flow(
        &self,
        p_map: f64,
        speed_rad_s: f64,
        throttle_pct: f64,
        ambient_k: f64,
        ambient_pa: f64,
    ) -> f64 {
        let c = self.conditions(speed_rad_s, throttle_pct, ambient_k, ambient_pa);
        c.c_t * self.psi((p_map / c.p_up).min(1.0)).0
    }

    /// Speed-density air flow into the cylinders (E4), kg/s, >= 0, with intake temperature
    /// `t_intake_k`.
    #[inline]
    pub fn cylinder_flow(&self, p_map: f64, speed_rad_s: f64, t_intake_k: f64) -> f64 {
        if self.map_only || speed_rad_s <= 0.0 {
            return 0.0;
        }
        let ve = self.ve.eval(speed_rad_s * RPM_PER_RAD_S, p_map / 1000.0);
        speed_rad_s / (4.0 * PI) * self.vd * p_map * ve / (self.r * t_intake_k)
    }

    /// Residual `a (p - p_old) + m_i(p) - m_t(p)` and its derivative, kg/s and kg/(s Pa).
    #[inline]
    fn residual(
        &self,
        c: &StepConditions,
        row: &Row<'_>,
        a: f64,
        p_old: f64,
        p: f64,
    ) -> (f64, f64) {
        let (ve, dve) = row.eval(p / 1000.0);
        let m_i = c.c_i * p * ve;
        let dm_i = c.c_i * (ve + p * dve / 1000.0);
        let pr = (p / c.p_up).min(1.0);
        let (psi, dpsi) = self.psi(pr);
        let m_t = c.c_t * psi;
        let dm_t = c.c_t * dpsi / c.p_up;
        (a * (p - p_old) + m_i - m_t, a + dm_i - dm_t)
    }

    /// Root of the monotone residual on [1 Pa, 1.5 max(p_up, p_old)] by a safeguarded Newton
    /// iteration (bisection when a Newton step leaves the bracket or does not shrink it fast
    /// enough). Returns the root and the number of residual evaluations.
    fn solve(&self, c: &StepConditions, a: f64, p_old: f64, guess: f64) -> (f64, u32) {
        let row = Row::new(&self.ve, c.n);
        let mut lo = 1.0_f64;
        let mut hi = 1.5 * c.p_up.max(p_old);
        let mut p = guess.clamp(lo, hi);
        let mut dx_old = hi - lo;
        let mut dx = dx_old;
        let mut evals = 0;
        let (mut f, mut df) = self.residual(c, &row, a, p_old, p);
        evals += 1;
        for _ in 0..100 {
            if f == 0.0 {
                return (p, evals);
            }
            if f > 0.0 {
                hi = p;
            } else {
                lo = p;
            }
            let mut newton_ok = false;
            if df > 0.0 {
                let step = f / df;
                // converged (also catches Newton steps below one ulp of p)
                if step.abs() <= TOL_REL * p {
                    return (p - step, evals);
                }
                let pn = p - step;
                newton_ok = pn > lo && pn < hi && (2.0 * f).abs() <= (dx_old * df).abs();
            }
            dx_old = dx;
            let p_next = if newton_ok {
                dx = f / df;
                p - dx
            } else {
                dx = 0.5 * (hi - lo);
                lo + dx
            };
            if hi - lo <= TOL_REL * hi {
                return (p_next, evals);
            }
            p = p_next;
            let r = self.residual(c, &row, a, p_old, p);
            f = r.0;
            df = r.1;
            evals += 1;
        }
        (p, evals)
    }

    /// One backward-Euler step of (E5): `p_new = p_old + dt (R T_i / V_man) (m_t(p_new) -
    /// m_i(p_new))` with throttle, speed and upstream state held at their step values; the
    /// fast solver (typically 2-5 residual evaluations, relative tolerance 1e-10).
    /// The fuelling decision of `u` is not read.
    pub fn manifold_step(&self, dt: f64, p_old: f64, u: &EngineInputs) -> f64 {
        self.manifold_step_counted(dt, p_old, u).0
    }

    fn manifold_step_counted(&self, dt: f64, p_old: f64, u: &EngineInputs) -> (f64, u32, f64) {
        let c = self.conditions(
            u.speed_rad_s,
            u.throttle_pct,
            u.ambient_temp_k,
            u.ambient_pressure_pa,
        );
        let a = self.v_man / (dt * self.r * c.t_up);
        let (p, evals) = self.solve(&c, a, p_old, p_old);
        (p, evals, c.t_up)
    }

    /// The SPEC's reference solution of the same backward-Euler step: 50 halvings of
    /// [1 Pa, 1.5 max(p_up, p_old)] on `p - p_old - dt (R T_i / V_man)(m_t(p) - m_i(p))`
    /// (slow; for tests). The fuelling decision of `u` is not read.
    pub fn manifold_step_bisection(&self, dt: f64, p_old: f64, u: &EngineInputs) -> f64 {
        let c = self.conditions(
            u.speed_rad_s,
            u.throttle_pct,
            u.ambient_temp_k,
            u.ambient_pressure_pa,
        );
        let g = dt * self.r * c.t_up / self.v_man;
        let (mut lo, mut hi) = (1.0_f64, 1.5 * c.p_up.max(p_old));
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            let m_t = c.c_t * self.psi((mid / c.p_up).min(1.0)).0;
            let m_i = self.cylinder_flow(mid, c.w, c.t_up);
            if mid - p_old - g * (m_t - m_i) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Steady manifold pressure where `m_t = m_i` (speed-density equilibrium), Pa, at
    /// `speed_rad_s`, `throttle_pct` and ambient `ambient_k`, `ambient_pa`.
    pub fn steady_manifold_pressure(
        &self,
        speed_rad_s: f64,
        throttle_pct: f64,
        ambient_k: f64,
        ambient_pa: f64,
    ) -> f64 {
        let c = self.conditions(speed_rad_s, throttle_pct, ambient_k, ambient_pa);
        self.solve(&c, 0.0, c.p_up, 0.5 * c.p_up).0
    }

    /// Steady brake torque (E1-E7 at the speed-density equilibrium, fuelled), Nm.
    pub fn steady_torque(
        &self,
        speed_rad_s: f64,
        throttle_pct: f64,
        ambient_k: f64,
        ambient_pa: f64,
    ) -> f64 {
        if self.map_only {
            let tf = self.friction_torque(speed_rad_s);
            let x = (throttle_pct / 100.0).clamp(0.0, 1.0);
            return -tf + x * (self.wot_torque(speed_rad_s) + tf);
        }
        let p = self.steady_manifold_pressure(speed_rad_s, throttle_pct, ambient_k, ambient_pa);
        let (_, t_up) = self.upstream(speed_rad_s, throttle_pct, ambient_k, ambient_pa);
        let m_i = self.cylinder_flow(p, speed_rad_s, t_up);
        self.bt.eval(speed_rad_s * RPM_PER_RAD_S, 1000.0 * m_i)
    }

    /// Steady WOT torque of the dynamic equations (100 % throttle), Nm.
    pub fn wot_torque_steady(&self, speed_rad_s: f64, ambient_k: f64, ambient_pa: f64) -> f64 {
        self.steady_torque(speed_rad_s, 100.0, ambient_k, ambient_pa)
    }

    /// Fuelled brake torque at the present state, Nm (E7, or the map-only load law).
    #[inline]
    fn fuelled_torque(&self, n: f64, tf: f64, m_i: f64) -> f64 {
        if self.map_only {
            -tf + self.load_state * (self.params.wot_torque.eval(n) + tf)
        } else {
            self.bt.eval(n, 1000.0 * m_i)
        }
    }

    /// y = g(x, u): the outputs at the present state for `fuel_on` and `speed_rad_s` (pure).
    pub fn outputs(&self, fuel_on: bool, speed_rad_s: f64) -> EngineOutputs {
        let w = speed_rad_s.max(0.0);
        let n = w * RPM_PER_RAD_S;
        let tf = self.friction_torque(w);
        let turning = speed_rad_s > 0.0;
        let m_i = self.cylinder_flow(self.p_map, w, self.t_intake);
        // T_b is read only fuelled, for the E14 report after a fuelled step, and by the
        // map-only air flow: an unfuelled engine (most of a charge-depleting run) skips it.
        let t_b = if self.fuelled_prev || (turning && (fuel_on || self.map_only)) {
            self.fuelled_torque(n, tf, m_i)
        } else {
            0.0
        };
        let fuelled = fuel_on && turning;
        let torque = if !turning {
            0.0
        } else if fuel_on {
            t_b
        } else {
            -tf
        };
        let reported_torque = if self.fuelled_prev { t_b } else { -tf };
        // The fuel-map cell at (N, T): for the fuel and emissions when fuelled, and for the
        // map-only air flow (located once for both).
        let cell = (fuelled || (self.map_only && turning)).then(|| {
            let t = if self.map_only {
                t_b.min(self.params.wot_torque.eval(n))
            } else {
                t_b
            };
            self.params.fuel_rate.cell(n, t)
        });
        let mut o = EngineOutputs {
            torque,
            reported_torque,
            friction_torque: tf,
            manifold_pressure: if self.map_only {
                self.p_amb_state
            } else {
                self.p_map
            },
            air_mass_flow: match (self.map_only, &cell) {
                (true, Some(c)) => c.eval(&self.params.fuel_rate).max(0.0) / 1000.0 * self.afr,
                (true, None) => 0.0,
                (false, _) => m_i,
            },
            fuel_used: self.fuel_used,
            ..EngineOutputs::default()
        };
        if let (true, Some(cell)) = (fuelled, cell) {
            let s = self.fuel_scale;
            // The located cell serves the emission maps too (when they share the axes).
            let m_f = cell.eval(&self.params.fuel_rate).max(0.0) * 1e-3 * s;
            o.fuel_rate = m_f;
            o.fuel_power = m_f * self.lhv;
            match &self.emis {
                Some(ts) => {
                    let [co2, co, hc, nox] = [
                        cell.eval(&ts[0]),
                        cell.eval(&ts[1]),
                        cell.eval(&ts[2]),
                        cell.eval(&ts[3]),
                    ];
                    o.co2_rate = co2.max(0.0) * 1e-3 * s;
                    o.co_rate = co.max(0.0) * 1e-3 * s;
                    o.hc_rate = hc.max(0.0) * 1e-3 * s;
                    o.nox_rate = nox.max(0.0) * 1e-3 * s;
                }
                None => o.co2_rate = CO2_PER_C * self.w_c * m_f,
            }
        }
        o
    }

    /// Advances the state over `dt` s with the inputs `u` of the step: fuel used and
    /// emissions (explicit Euler with the rates of [`outputs`](Engine::outputs)), the manifold
    /// pressure (backward Euler, E5), the intake temperature and the E14 fuelling state. In the
    /// first update the manifold starts at the ambient pressure (unless set explicitly).
    pub fn update(&mut self, dt: f64, u: &EngineInputs) {
        self.step(dt, u);
    }

    /// Starts the manifold at the ambient pressure before the first update.
    fn initialize(&mut self, ambient_pa: f64) {
        if !self.initialized {
            self.p_map = ambient_pa;
            self.initialized = true;
        }
    }

    /// [`update`](Engine::update) with the step's outputs `o` already computed (by
    /// [`outputs`](Engine::outputs) with the same fuelling and speed).
    pub fn update_with(&mut self, o: &EngineOutputs, dt: f64, u: &EngineInputs) {
        self.initialize(u.ambient_pressure_pa);
        self.fuel_used += o.fuel_rate * dt;
        self.totals.co2 += o.co2_rate * dt;
        self.totals.co += o.co_rate * dt;
        self.totals.hc += o.hc_rate * dt;
        self.totals.nox += o.nox_rate * dt;
        if self.map_only {
            let target = (u.throttle_pct / 100.0).clamp(0.0, 1.0);
            let f = if self.tau_map > 0.0 {
                1.0 - (-dt / self.tau_map).exp()
            } else {
                1.0
            };
            self.load_state += f * (target - self.load_state);
            self.p_amb_state = u.ambient_pressure_pa;
            self.t_intake = u.ambient_temp_k;
        } else {
            let (p, evals, t_up) = self.manifold_step_counted(dt, self.p_map, u);
            self.p_map = p;
            self.last_evals = evals;
            self.t_intake = t_up;
        }
        self.fuelled_prev = u.fuel_on;
    }

    /// One step: the outputs at the state of t_k (returned), then the update to t_k + dt.
    pub fn step(&mut self, dt: f64, u: &EngineInputs) -> EngineOutputs {
        self.initialize(u.ambient_pressure_pa);
        let o = self.outputs(u.fuel_on, u.speed_rad_s);
        self.update_with(&o, dt, u);
        o
    }

    /// Air per cylinder per cycle (E6), mg, for an air flow `air_kg_s` at `speed_rad_s`.
    pub fn air_per_cylinder_mg(&self, air_kg_s: f64, speed_rad_s: f64) -> f64 {
        if speed_rad_s <= 0.0 {
            return 0.0;
        }
        1e6 * air_kg_s * 4.0 * PI / (speed_rad_s * self.cylinders)
    }

    /// Heat capacity ratio k used by the throttle model, -.
    pub fn heat_capacity_ratio(&self) -> f64 {
        self.k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LEA: &str = include_str!("../../data/reference/wsu_p2/engine_lea.json");

    fn lea() -> Engine {
        Engine::from_json(&serde_json::from_str(LEA).expect("json")).expect("loads")
    }

    #[test]
    fn psi_function_of_the_spec() {
        let e = lea();
        assert!((e.pr_crit - 0.5283).abs() < 1e-4);
        assert!((e.psi_choked - 0.6847).abs() < 1e-4);
        assert_eq!(e.psi(1.0), (0.0, 0.0));
        assert_eq!(e.psi(1.2).0, 0.0, "no reverse flow");
        assert_eq!(e.psi(0.1).0, e.psi_choked);
        // continuous at the critical ratio, equal to the power-law form
        let below = e.psi(e.pr_crit * (1.0 - 1e-9)).0;
        let above = e.psi(e.pr_crit * (1.0 + 1e-9)).0;
        assert!((below - above).abs() < 1e-6);
        let pr: f64 = 0.8;
        let direct = (7.0 * (pr.powf(2.0 / 1.4) - pr.powf(2.4 / 1.4))).sqrt();
        assert!((e.psi(pr).0 - direct).abs() < 1e-14);
        // derivative against a central difference
        let h = 1e-7;
        let fd = (e.psi(pr + h).0 - e.psi(pr - h).0) / (2.0 * h);
        assert!((e.psi(pr).1 - fd).abs() < 1e-6 * fd.abs());
    }

    #[test]
    fn residual_derivative_matches_finite_difference() {
        let e = lea();
        for &(rpm, thr, p) in &[
            (800.0, 3.0, 26_789.0),
            (3000.0, 40.0, 72_345.0),
            (5000.0, 100.0, 99_123.0),
        ] {
            let c = e.conditions(rpm / RPM_PER_RAD_S, thr, 298.15, 101_325.0);
            let row = Row::new(&e.ve, c.n);
            let a = 1e-6;
            let h = 1e-3;
            let (_, d) = e.residual(&c, &row, a, 50_000.0, p);
            let fd = (e.residual(&c, &row, a, 50_000.0, p + h).0
                - e.residual(&c, &row, a, 50_000.0, p - h).0)
                / (2.0 * h);
            assert!(
                (d - fd).abs() < 1e-5 * fd.abs(),
                "{rpm} {thr} {p}: {d} vs {fd}"
            );
            // the row cut equals the bilinear table
            let (v, _) = row.eval(p / 1000.0);
            assert!((v - e.ve.eval(rpm, p / 1000.0)).abs() < 1e-14);
        }
    }

    #[test]
    fn friction_formula_e8() {
        let e = lea();
        let tf = e.friction_torque(3000.0 / RPM_PER_RAD_S);
        let fmep = 0.97 + 0.15 * 3.0 + 0.05 * 9.0;
        assert!((tf - fmep * 1e5 * 0.002384 / (4.0 * PI)).abs() < 1e-12);
        assert!((tf - e.params().friction_torque.eval(3000.0)).abs() < 0.01);
    }
}
