//! Debugging aids shared by `sim_probe` and `trace`: gains and world
//! constants overridden from the environment (`PS_STAGING`, `PS_TILT`,
//! `PS_MARGIN`, `PS_PRESS`, `PS_CLEARANCE`, `PS_SLOW`, `PS_SLIDE`, `PS_PRESS_SPEED`, `PS_PLACE_HEADING`, `PS_CONNECT`,
//! `PS_BRAKE`, `PS_RELEASE`, `PS_MAKE_WAY`, `PS_GIVE_WAY`, `PS_GIVE_WAY_HORIZON`,
//! `PS_GRAZE`, `PS_GRAZE_GAP`).

use puzzleswarm::sim::FormationCase;

/// Applies every `PS_*` variable that is set to `case` (a value that does
/// not parse is an error naming the variable).
pub fn apply(case: &mut FormationCase) {
    let get = |name: &str| {
        std::env::var(name).ok().map(|v| {
            v.parse::<f64>()
                .unwrap_or_else(|_| panic!("{name}={v} is not a number"))
        })
    };
    if let Some(v) = get("PS_STAGING") {
        case.control.staging_distance = v;
    }
    if let Some(v) = get("PS_TILT") {
        case.control.staging_tilt = v;
    }
    if let Some(v) = get("PS_RELEASE") {
        case.control.release_distance = v;
    }
    if let Some(v) = get("PS_MAKE_WAY") {
        case.control.make_way_margin = v;
    }
    if let Some(v) = get("PS_GIVE_WAY") {
        case.control.give_way_margin = v;
    }
    if let Some(v) = get("PS_GIVE_WAY_HORIZON") {
        case.control.give_way_horizon = v;
    }
    if let Some(v) = get("PS_MARGIN") {
        case.control.avoid_margin = v;
    }
    if let Some(v) = get("PS_SLOW") {
        case.control.slow_distance = v;
    }
    if let Some(v) = get("PS_CLEARANCE") {
        case.control.neighbour_clearance = v;
    }
    if let Some(v) = get("PS_GRAZE") {
        case.control.graze_speed = v;
    }
    if let Some(v) = get("PS_GRAZE_GAP") {
        case.control.graze_gap = v;
    }
    if let Some(v) = get("PS_PRESS") {
        case.control.side_press = v;
    }
    if let Some(v) = get("PS_SLIDE") {
        case.world.slide_speed = v;
    }
    if let Some(v) = get("PS_PRESS_SPEED") {
        case.world.press_speed = v;
    }
    if let Some(v) = get("PS_PLACE_HEADING") {
        case.control.place_heading = v;
    }
    if let Some(v) = get("PS_CONNECT") {
        case.control.connect_distance = v;
    }
    if let Some(v) = get("PS_BRAKE") {
        case.world.brake_weight = v;
    }
}
