//! A synthetic pilot standing in for the paper's human data (which is not public).

use crate::error::{DynamicsError, Result};
use crate::linear::{BoxRegion, InputBounds, LinearSystem};
use crate::multirotor::{ALPHA, Multirotor, PX, THETA, THRUST, VX, VY};
use crate::scenario::Scenario;
use rand::{Rng, RngExt};

/// A uniform distribution on `[lo, hi]`, drawn as `lo + (hi - lo) U`, `U` in `[0, 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uniform {
    /// The lower end.
    pub lo: f64,
    /// The upper end.
    pub hi: f64,
}

impl Uniform {
    /// `U(lo, hi)`.
    pub const fn new(lo: f64, hi: f64) -> Self {
        Uniform { lo, hi }
    }

    /// One draw.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        self.lo + (self.hi - self.lo) * rng.random::<f64>()
    }
}

/// Signal-dependent noise: standard deviation `floor + relative * |command|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseLevel {
    /// The standard deviation at a zero command.
    pub floor: f64,
    /// The growth of the standard deviation with the command's size.
    pub relative: f64,
}

/// The distributions trials are drawn from. [`Default`] is the documented pilot.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotConfig {
    /// Reaction time after the obstacle appears, s: `U(0.2, 0.6)`.
    pub reaction_time: Uniform,
    /// Descent speed the pilot holds, m/s (`vy = -speed`): `U(1.9, 2.1)`.
    pub descent_speed: Uniform,
    /// Gain of the thrust on the descent-speed error, N per m/s: `U(0.15, 0.35)`.
    pub descent_gain: Uniform,
    /// Reduction of the descent speed while evading, m/s: `U(0.6, 1.2)`.
    pub brake: Uniform,
    /// How long the pilot brakes, s after the reaction: `U(0.8, 1.4)`.
    pub brake_duration: Uniform,
    /// Size of the evasive stick pulse, in `alpha`: `U(0.06, 0.10)`.
    pub strength: Uniform,
    /// Length `tau` of the pulse's phases (`tau, 2 tau, tau`), s: `U(0.7, 0.9)`.
    pub pulse_phase: Uniform,
    /// Closed-loop lateral bandwidth of the recovery (pole at `-p`), 1/s: `U(1.0, 1.5)`.
    pub recovery_bandwidth: Uniform,
    /// Lane-keeping bandwidth as a fraction of the recovery bandwidth: 0.3.
    pub lane_keeping_ratio: f64,
    /// Time constant of the stick lag during the pulse, s: 0.1.
    pub stick_lag: f64,
    /// Probability of evading to the left (`-x`): 0.5.
    pub left_probability: f64,
    /// Step-to-step correlation `rho` of the input noise: 0.9 (time constant ~0.4 s at dt = 0.04).
    pub noise_correlation: f64,
    /// Noise on `alpha`: sd `0.001 + 0.1 |alpha_cmd|`.
    pub alpha_noise: NoiseLevel,
    /// Noise on `T`: sd `0.003 + 0.1 |T_cmd - T_hold|`.
    pub thrust_noise: NoiseLevel,
    /// Half-widths of the uniform jitter of the start state around the scenario's
    /// `[px, py, theta, vx, vy, omega]` (`vy` around `-descent_speed`):
    /// `[0.5, 0.5, 0, 0.1, 0.1, 0]`.
    pub start_jitter: [f64; 6],
}

impl Default for PilotConfig {
    fn default() -> Self {
        PilotConfig {
            reaction_time: Uniform::new(0.2, 0.6),
            descent_speed: Uniform::new(1.9, 2.1),
            descent_gain: Uniform::new(0.15, 0.35),
            brake: Uniform::new(0.6, 1.2),
            brake_duration: Uniform::new(0.8, 1.4),
            strength: Uniform::new(0.06, 0.10),
            pulse_phase: Uniform::new(0.7, 0.9),
            recovery_bandwidth: Uniform::new(1.0, 1.5),
            lane_keeping_ratio: 0.3,
            stick_lag: 0.1,
            left_probability: 0.5,
            noise_correlation: 0.9,
            alpha_noise: NoiseLevel { floor: 0.001, relative: 0.1 },
            thrust_noise: NoiseLevel { floor: 0.003, relative: 0.1 },
            start_jitter: [0.5, 0.5, 0.0, 0.1, 0.1, 0.0],
        }
    }
}

/// One trial's draw.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialParams {
    /// Reaction time, s.
    pub reaction_time: f64,
    /// Evasion side: `1` right (`+x`), `-1` left.
    pub side: f64,
    /// Pulse size, in `alpha`.
    pub strength: f64,
    /// Pulse phase length `tau`, s.
    pub pulse_phase: f64,
    /// Descent-speed reduction while evading, m/s.
    pub brake: f64,
    /// Braking time, s.
    pub brake_duration: f64,
    /// Descent speed held, m/s.
    pub descent_speed: f64,
    /// Thrust gain on the descent-speed error.
    pub descent_gain: f64,
    /// Recovery bandwidth, 1/s.
    pub recovery_bandwidth: f64,
    /// The start state.
    pub x0: [f64; 6],
}

/// A flown trial: `states[k]` is `x_k` and `inputs[k]` the input applied on
/// `[t_k, t_{k+1})`, so `states[k + 1] = A states[k] + B inputs[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// The draw.
    pub params: TrialParams,
    /// `x_0 .. x_{K-1}`.
    pub states: Vec<[f64; 6]>,
    /// `u_0 .. u_{K-1}`.
    pub inputs: Vec<[f64; 2]>,
}

impl Trial {
    /// Whether some logged state lies in `region`.
    pub fn enters(&self, region: &BoxRegion) -> bool {
        self.states.iter().any(|x| region.contains(x))
    }
}

/// The synthetic pilot on a scenario's multi-rotor.
///
/// # The model
///
/// A closed-loop operator flying the multi-rotor down the centre line at a constant
/// descent speed, who, after a reaction time, makes an evasive sidestep around the
/// pop-up obstacle. Per trial ([`TrialParams`], drawn by [`Pilot::draw_trial`] from the
/// uniform distributions of [`PilotConfig`]):
///
/// 1. **Lane keeping** (`t < reaction_time`): lateral feedback on the offset from the
///    track line, the lateral velocity and the attitude,
///    `alpha = -(kp (px - x_track) + kd vx + ka theta)`, with gentle gains
///    ([`Multirotor::lateral_gains`] at `lane_keeping_ratio * recovery_bandwidth`).
/// 2. **Evasive pulse** (`reaction_time <= t < reaction_time + 4 tau`): a ballistic
///    stick movement, `side * strength` for `tau`, `-side * strength` for `2 tau`, then
///    `side * strength` for `tau` (the rest-to-rest pattern of a triple integrator, which
///    the lateral channel nearly is), through a first-order stick lag. The pilot also
///    brakes: the descent-speed target drops by `brake` for `brake_duration`.
/// 3. **Recovery** (after the pulse): the lateral feedback again, with the poles at
///    `-recovery_bandwidth`, holding the offset reached at the end of the pulse.
///
/// Throughout, the thrust is feedback on the descent-speed error,
/// `T = -k1 m v_ref - descent_gain (vy - v_ref)` (the first term holds `vy = v_ref`, see
/// [`Multirotor::hold_thrust`]). Both inputs carry AR(1) noise, correlated in time like a
/// hand on a stick, whose size grows with the command (signal-dependent motor noise):
/// `alpha = alpha_cmd + (floor + relative |alpha_cmd|) e_k`, likewise for `T` with
/// `|T_cmd - T_hold|`, where `e_{k+1} = rho e_k + sqrt(1 - rho^2) w_k`, `w_k` uniform
/// with unit variance. The inputs are then clamped to the bounds. Every random draw is
/// uniform (no transcendental functions), so the logs are the same bits on every
/// platform.
///
/// The trial starts at the scenario's start state plus a uniform jitter, with
/// `vy = -descent_speed` plus a jitter, at the moment the obstacle appears (`t = 0`).
#[derive(Debug, Clone)]
pub struct Pilot {
    config: PilotConfig,
    model: Multirotor,
    system: LinearSystem,
    dt: f64,
    track_x: f64,
    start: [f64; 6],
    bounds: InputBounds,
}

impl Pilot {
    /// The pilot on `scenario`, which must use the multi-rotor. It follows the lane line
    /// nearest the start position (the centre line of the default scenario; the start
    /// `px` when there are no lanes) and respects the scenario's input bounds (the
    /// paper's when none are given).
    pub fn new(config: PilotConfig, scenario: &Scenario) -> Result<Self> {
        let model = *scenario.multirotor().ok_or(DynamicsError::NotMultirotor { what: "the synthetic pilot" })?;
        scenario.validate()?;
        let system = scenario.linear_system()?;
        let x0 = scenario.start_state_or_mean();
        let start: [f64; 6] = x0.try_into().expect("a validated multi-rotor scenario has 6 states");
        let track_x = scenario
            .lanes
            .iter()
            .copied()
            .min_by(|a, b| (a - start[PX]).abs().total_cmp(&(b - start[PX]).abs()))
            .unwrap_or(start[PX]);
        let bounds = scenario.input_bounds.clone().unwrap_or_else(InputBounds::paper);
        Ok(Pilot { config, model, system, dt: scenario.dt, track_x, start, bounds })
    }

    /// The pilot's configuration.
    pub fn config(&self) -> &PilotConfig {
        &self.config
    }

    /// The system it flies.
    pub fn system(&self) -> &LinearSystem {
        &self.system
    }

    /// The input bounds it respects.
    pub fn bounds(&self) -> &InputBounds {
        &self.bounds
    }

    /// The x of the line it follows before evading.
    pub fn track_x(&self) -> f64 {
        self.track_x
    }

    /// Draws one trial's parameters (a fixed order of draws: reaction time, side,
    /// strength, pulse phase, brake, brake duration, descent speed, descent gain,
    /// recovery bandwidth, then the start jitter of each state in order).
    pub fn draw_trial<R: Rng + ?Sized>(&self, rng: &mut R) -> TrialParams {
        let c = &self.config;
        let reaction_time = c.reaction_time.sample(rng);
        let side = if rng.random::<f64>() < c.left_probability { -1.0 } else { 1.0 };
        let strength = c.strength.sample(rng);
        let pulse_phase = c.pulse_phase.sample(rng);
        let brake = c.brake.sample(rng);
        let brake_duration = c.brake_duration.sample(rng);
        let descent_speed = c.descent_speed.sample(rng);
        let descent_gain = c.descent_gain.sample(rng);
        let recovery_bandwidth = c.recovery_bandwidth.sample(rng);
        let mut x0 = self.start;
        x0[VY] = -descent_speed;
        for (x, h) in x0.iter_mut().zip(c.start_jitter) {
            *x += Uniform::new(-h, h).sample(rng);
        }
        TrialParams {
            reaction_time,
            side,
            strength,
            pulse_phase,
            brake,
            brake_duration,
            descent_speed,
            descent_gain,
            recovery_bandwidth,
            x0,
        }
    }

    /// Flies a trial for `steps` logged steps (`k = 0 .. steps - 1`), drawing the input
    /// noise from `rng` (two draws to start the noise, then two a step: `alpha`, `T`).
    pub fn fly<R: Rng + ?Sized>(&self, p: &TrialParams, rng: &mut R, steps: usize) -> Trial {
        let c = &self.config;
        let unit = Uniform::new(-3f64.sqrt(), 3f64.sqrt());
        let rho = c.noise_correlation;
        let innovation = (1.0 - rho * rho).sqrt();
        let mut e_alpha = unit.sample(rng);
        let mut e_thrust = unit.sample(rng);
        let (kp, kd, ka) = self.model.lateral_gains(p.recovery_bandwidth);
        let (lkp, lkd, lka) = self.model.lateral_gains(c.lane_keeping_ratio * p.recovery_bandwidth);
        let v_ref = -p.descent_speed;
        let hold = self.model.hold_thrust(v_ref);
        let tau = p.pulse_phase;
        let lag_gain = (self.dt / c.stick_lag).min(1.0);
        let mut stick = 0.0;
        let mut hold_x = self.track_x;
        let mut x = p.x0;
        let mut next = [0.0; 6];
        let mut states = Vec::with_capacity(steps);
        let mut inputs = Vec::with_capacity(steps);
        for k in 0..steps {
            let t = k as f64 * self.dt;
            let s = t - p.reaction_time;
            let mut vr = v_ref;
            let alpha_cmd = if s < 0.0 {
                -(lkp * (x[PX] - self.track_x) + lkd * x[VX] + lka * x[THETA])
            } else if s < 4.0 * tau {
                let phase = if s < tau || s >= 3.0 * tau { 1.0 } else { -1.0 };
                stick += (p.side * p.strength * phase - stick) * lag_gain;
                if s < p.brake_duration {
                    vr = v_ref + p.brake;
                }
                hold_x = x[PX];
                stick
            } else {
                -(kp * (x[PX] - hold_x) + kd * x[VX] + ka * x[THETA])
            };
            let thrust_cmd = self.model.hold_thrust(vr) - p.descent_gain * (x[VY] - vr);
            let mut u = [0.0; 2];
            u[ALPHA] = alpha_cmd + (c.alpha_noise.floor + c.alpha_noise.relative * alpha_cmd.abs()) * e_alpha;
            u[THRUST] =
                thrust_cmd + (c.thrust_noise.floor + c.thrust_noise.relative * (thrust_cmd - hold).abs()) * e_thrust;
            self.bounds.clamp(&mut u);
            states.push(x);
            inputs.push(u);
            self.system.step_into(&x, &u, &mut next);
            x = next;
            e_alpha = rho * e_alpha + innovation * unit.sample(rng);
            e_thrust = rho * e_thrust + innovation * unit.sample(rng);
        }
        Trial { params: p.clone(), states, inputs }
    }

    /// Draws and flies one trial.
    pub fn run_trial<R: Rng + ?Sized>(&self, rng: &mut R, steps: usize) -> Trial {
        let p = self.draw_trial(rng);
        self.fly(&p, rng, steps)
    }

    /// Flies trials until `count` of them never enter `obstacle` (all count when it is
    /// none), as the paper kept only successful landings. Returns the kept trials and
    /// the number rejected.
    pub fn successful_trials<R: Rng + ?Sized>(
        &self,
        rng: &mut R,
        count: usize,
        steps: usize,
        obstacle: Option<&BoxRegion>,
    ) -> (Vec<Trial>, usize) {
        let mut kept = Vec::with_capacity(count);
        let mut rejected = 0;
        while kept.len() < count {
            let trial = self.run_trial(rng, steps);
            if obstacle.is_some_and(|o| trial.enters(o)) {
                rejected += 1;
            } else {
                kept.push(trial);
            }
        }
        (kept, rejected)
    }
}
