//! Couplings judged from the mocap: a goal pair counts as coupled when,
//! averaged over a short window, its two robots sit flush in the goal's
//! relation (Alg. 3 lines 3–4 and 14, for every goal pair whatever its
//! phase).
//!
//! Knobs that latch pull the bodies flush: the chamfer centres each knob in
//! its hole. Two robots stopped a few millimetres short are not latched,
//! whatever a looser threshold would say, and a threshold that is looser
//! than the lab's latch range counts pairs that never latched. Averaging
//! the relative pose (not the error's norm) over the window takes the
//! mocap's noise down by the square root of the samples, so the flush test
//! can be tight: with 0.5 mm of noise per axis and 100 Hz, a 0.1 s window
//! leaves about 0.3 mm.

use crate::geometry::{dist, wrap_angle, Pose};
use std::collections::VecDeque;

/// The recent relative poses of one robot pair: `b` in `a`'s frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PairWindow {
    samples: VecDeque<(f64, Pose)>,
}

/// Fewest samples a mean is taken over.
const MIN_SAMPLES: usize = 3;

impl PairWindow {
    /// Adds the relative pose seen at `t` and forgets what is older than
    /// `window` s.
    pub fn push(&mut self, t: f64, relative: Pose, window: f64) {
        if self.samples.back().is_some_and(|(last, _)| t < *last) {
            self.samples.clear(); // time went back: a new epoch
        }
        self.samples.push_back((t, relative));
        while self.samples.front().is_some_and(|(s, _)| t - s > window) {
            self.samples.pop_front();
        }
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.samples.clear();
    }

    /// The mean relative pose over the window (headings averaged as
    /// differences from the latest), once it holds enough samples.
    pub fn mean(&self) -> Option<Pose> {
        if self.samples.len() < MIN_SAMPLES {
            return None;
        }
        let (_, last) = *self.samples.back()?;
        let k = self.samples.len() as f64;
        let (mut x, mut y, mut dth) = (0.0, 0.0, 0.0);
        for (_, p) in &self.samples {
            x += p.x;
            y += p.y;
            dth += wrap_angle(p.theta - last.theta);
        }
        Some(Pose::new(x / k, y / k, wrap_angle(last.theta + dth / k)))
    }
}

/// Contact distance (m) and relative-heading error (rad) of a pair whose
/// `b` sits at `relative` in `a`'s frame, for connection points `offsets`
/// (in each robot's own frame) and the goal's relative heading `goal_theta`.
pub fn errors(relative: &Pose, offsets: [[f64; 2]; 2], goal_theta: f64) -> (f64, f64) {
    let cb = relative.transform_point(offsets[1]);
    (
        dist(offsets[0], cb),
        wrap_angle(relative.theta - goal_theta),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn the_mean_takes_the_noise_down_and_forgets_old_samples() {
        let flush = Pose::new(-0.05, 0.0, 0.0);
        let noise = Normal::new(0.0, 0.0007).unwrap(); // two robots' 0.5 mm
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let mut w = PairWindow::default();
        assert!(w.mean().is_none());
        let offsets = [[-0.025, 0.025], [0.025, 0.025]];
        let mut single = 0.0f64;
        for k in 0..10 {
            let seen = Pose::new(
                flush.x + noise.sample(&mut rng),
                flush.y + noise.sample(&mut rng),
                0.01 * noise.sample(&mut rng),
            );
            single = single.max(errors(&seen, offsets, 0.0).0);
            w.push(k as f64 * 0.01, seen, 0.1);
        }
        let (d, h) = errors(&w.mean().unwrap(), offsets, 0.0);
        assert!(d < 0.6e-3 && h.abs() < 0.01, "{d} {h}");
        assert!(single > d, "one frame is noisier: {single} vs {d}");
        // 2 mm short for a while: the old flush samples leave the window
        for k in 10..30 {
            w.push(k as f64 * 0.01, Pose::new(-0.052, 0.0, 0.0), 0.1);
        }
        let (d, _) = errors(&w.mean().unwrap(), offsets, 0.0);
        assert!((d - 0.002).abs() < 1e-9, "{d}");
    }

    #[test]
    fn headings_average_across_the_wrap() {
        let mut w = PairWindow::default();
        for (k, th) in [3.1, -3.1, 3.12, -3.12].iter().enumerate() {
            w.push(k as f64 * 0.01, Pose::new(0.0, 0.0, *th), 1.0);
        }
        let m = w.mean().unwrap();
        assert!(
            wrap_angle(m.theta - std::f64::consts::PI).abs() < 0.02,
            "{m:?}"
        );
    }
}
