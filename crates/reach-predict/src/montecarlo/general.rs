//! The general loop: one sample after the other, any system and input law.

use super::laws::draw_input;
use super::stream::Stream;
use super::{Prepared, SparseRows};
use crate::params::ValidMonteCarloParams;
use gmm_core::Mixture;
use hilcps_dynamics::LinearSystem;
use rand::RngExt;

/// The scale of the class a uniform draw `v` in `[0, 1)` falls in (cumulative weights;
/// the last class takes what rounding leaves over).
fn pick_class(classes: &[gmr::ScaleClass], v: f64) -> f64 {
    let mut acc = 0.0;
    for c in classes {
        acc += c.weight;
        if v < acc {
            return c.scale;
        }
    }
    classes[classes.len() - 1].scale
}

/// Everything a chunk of samples needs.
pub(super) struct Run<'a> {
    pub sys: &'a LinearSystem,
    pub initial: &'a Mixture,
    pub sparse: &'a SparseRows,
    pub law: &'a Prepared<'a>,
    pub mc: &'a ValidMonteCarloParams,
    pub slot: &'a [usize],
    pub first: usize,
}

/// Samples `first..first + count`, recording into `outs`.
pub(super) fn run(r: &Run<'_>, outs: &mut [&mut [f64]], count: usize) {
    let (n, m) = (r.sys.state_dim(), r.sys.input_dim());
    let p = match r.law {
        Prepared::Latent(l, ..) => l.p,
        _ => 0,
    };
    let mut x = vec![0.0; n];
    let mut y = vec![0.0; n];
    let mut z = vec![0.0; n.max(m).max(p)];
    let mut u = vec![0.0; m];
    let mut h = vec![0.0; p];
    let mut xi = vec![0.0; 2 * p];
    let steps = r.mc.grid.steps;
    for s in 0..count {
        let mut rng = Stream::new(r.mc.seed, (r.first + s) as u64);
        r.initial.sample_into(&mut rng, &mut z[..n], &mut x);
        if r.slot[0] != usize::MAX {
            outs[r.slot[0]][s * n..(s + 1) * n].copy_from_slice(&x);
        }
        // One loop per input law, so the law is not re-matched every step.
        let mut advance = |k: usize, x: &mut Vec<f64>, y: &mut Vec<f64>, u: &[f64]| {
            r.sparse.apply(x, u, y);
            std::mem::swap(x, y);
            let slot = r.slot[k + 1];
            if slot != usize::MAX {
                outs[slot][s * n..(s + 1) * n].copy_from_slice(x);
            }
        };
        match r.law {
            Prepared::Independent(laws) => {
                for (k, step_law) in laws.iter().enumerate() {
                    draw_input(step_law, m, &mut rng, &mut z[..m], &mut u);
                    if let Some(c) = &r.mc.clip {
                        c.clamp(&mut u);
                    }
                    advance(k, &mut x, &mut y, &u);
                }
            }
            Prepared::Latent(laws, start, classes) => {
                // The trial's scale class (one uniform draw, only with more than one).
                let root_scale = match &classes[..] {
                    [one] => one.scale.sqrt(),
                    _ => pick_class(classes, rng.random::<f64>()).sqrt(),
                };
                start.sample_into(&mut rng, &mut z[..p], &mut h);
                for k in 0..steps {
                    laws.draw(k, &mut rng, &mut h, &mut z[..m], &mut xi, &mut u, root_scale);
                    if let Some(c) = &r.mc.clip {
                        c.clamp(&mut u);
                    }
                    advance(k, &mut x, &mut y, &u);
                }
            }
            Prepared::Uniform(b) => {
                for k in 0..steps {
                    b.sample_uniform_into(&mut rng, &mut u);
                    advance(k, &mut x, &mut y, &u);
                }
            }
        }
    }
}
