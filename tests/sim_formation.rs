//! The full loop in the physics world, in-process: controller, Eq. 10,
//! PWM-level robots, geometric latching, mocap noise.
//!
//! Formation from random starts is not yet reliable (see
//! docs/performance.md, `bench formation`); these seeds form today, so the
//! test guards the whole pipeline against regressions rather than measuring
//! the success rate.

use puzzleswarm::sim::{run_formation, FormationCase};

#[test]
fn mesh_2x2_with_a_pilot_forms_in_the_physics_world() {
    for seed in [11, 21] {
        let case = FormationCase {
            time_limit: 60.0,
            ..FormationCase::new("mesh:2,2", 1, seed)
        };
        let r = run_formation(&case).unwrap();
        assert!(r.formed, "seed {seed}: {r:?}");
        assert_eq!(
            r.pairs_total, 3,
            "the world latched every one of the three goal pairs"
        );
        assert_eq!(r.hard_collisions, 0, "seed {seed}");
        assert_eq!(r.unplanned_latches, 0, "seed {seed}");
        assert_eq!(r.qp_fallbacks, 0);
    }
}

#[test]
fn the_simulation_is_deterministic() {
    let case = FormationCase {
        time_limit: 20.0,
        ..FormationCase::new("line:4", 1, 3)
    };
    let a = run_formation(&case).unwrap();
    let b = run_formation(&case).unwrap();
    assert_eq!(a, b);
    assert!(a.ticks > 100);
}
