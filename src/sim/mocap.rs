//! The motion-capture model: poses sampled at a fixed rate with Gaussian
//! noise, delivered after a latency, with occasional occlusions.

use super::world::World;
use crate::geometry::{wrap_angle, Pose};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Mocap constants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MocapParams {
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Position noise (standard deviation per axis), m.
    pub noise_position: f64,
    /// Heading noise (standard deviation), rad.
    pub noise_heading: f64,
    /// Delay from capture to delivery, s.
    pub latency: f64,
    /// Probability that an object is missing from a frame.
    pub occlusion: f64,
}

impl Default for MocapParams {
    fn default() -> Self {
        MocapParams {
            rate_hz: 100.0,
            noise_position: 0.0002,
            noise_heading: 0.2f64.to_radians(),
            latency: 0.005,
            occlusion: 0.002,
        }
    }
}

/// One frame as the mocap system reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct MocapFrame {
    /// Frame counter, from 1.
    pub number: u32,
    /// When the poses were true, s of simulated time.
    pub capture_time: f64,
    /// When the frame reaches the ground station, s.
    pub delivery_time: f64,
    /// Pose per robot, `None` when occluded.
    pub poses: Vec<Option<Pose>>,
}

/// The mocap model.
#[derive(Debug, Clone)]
pub struct Mocap {
    params: MocapParams,
    rng: Pcg64,
    next_capture: f64,
    number: u32,
    in_flight: VecDeque<MocapFrame>,
}

impl Mocap {
    /// A mocap with its own seeded noise.
    pub fn new(params: MocapParams, seed: u64) -> Self {
        Mocap {
            params,
            rng: Pcg64::seed_from_u64(seed ^ 0x006d_6f63_6170),
            next_capture: 0.0,
            number: 0,
            in_flight: VecDeque::new(),
        }
    }

    /// Call after every world step: captures a frame when one is due and
    /// returns the frame that has arrived by now, if any (the newest one
    /// when several have).
    pub fn poll(&mut self, world: &World) -> Option<MocapFrame> {
        if world.time + 1e-12 >= self.next_capture {
            self.capture(world);
            self.next_capture += 1.0 / self.params.rate_hz;
        }
        let mut out = None;
        while self
            .in_flight
            .front()
            .is_some_and(|f| f.delivery_time <= world.time + 1e-12)
        {
            out = self.in_flight.pop_front();
        }
        out
    }

    fn capture(&mut self, world: &World) {
        self.number += 1;
        let pos = Normal::new(0.0, self.params.noise_position.max(0.0)).unwrap();
        let head = Normal::new(0.0, self.params.noise_heading.max(0.0)).unwrap();
        let poses = world
            .robots
            .iter()
            .map(|r| {
                if self.rng.random_bool(self.params.occlusion.clamp(0.0, 1.0)) {
                    return None;
                }
                Some(Pose::new(
                    r.pose.x + pos.sample(&mut self.rng),
                    r.pose.y + pos.sample(&mut self.rng),
                    wrap_angle(r.pose.theta + head.sample(&mut self.rng)),
                ))
            })
            .collect();
        self.in_flight.push_back(MocapFrame {
            number: self.number,
            capture_time: world.time,
            delivery_time: world.time + self.params.latency,
            poses,
        });
    }
}
