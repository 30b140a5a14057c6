//! `calibrate fit --write CONFIG`: the fitted `calibration` and `region` of
//! one robot merged into a lab's TOML file. Everything else in the file,
//! comments and layout included, stays as it was (`toml_edit`); the result
//! must still be a valid configuration before anything is written, and the
//! old file is kept next to it as `CONFIG.bak`.

use super::fit::CalibrationFit;
use super::CalibrateError;
use crate::config::LabConfig;
use std::path::{Path, PathBuf};
use toml_edit::{value, Array, DocumentMut, InlineTable};

/// `text` with `fit`'s values set on the `[[robot]]` named like its robot.
pub fn merge(text: &str, fit: &CalibrationFit) -> Result<String, String> {
    let mut doc: DocumentMut = text.parse().map_err(|e| format!("not valid TOML: {e}"))?;
    let robots = doc
        .get_mut("robot")
        .and_then(|i| i.as_array_of_tables_mut())
        .ok_or("has no [[robot]] entries")?;
    let entry = robots
        .iter_mut()
        .find(|t| t.get("name").and_then(|n| n.as_str()) == Some(fit.robot.as_str()))
        .ok_or_else(|| format!("has no [[robot]] named `{}`", fit.robot))?;
    let c = &fit.calibration;
    let mut cal = InlineTable::new();
    cal.insert("k_v", c.k_v.into());
    cal.insert("k_omega", c.k_omega.into());
    cal.insert("m_min", i64::from(c.m_min).into());
    cal.insert("m_max", i64::from(c.m_max).into());
    cal.insert("swap_wheels", c.swap_wheels.into());
    cal.fmt();
    let r = &fit.region;
    let mut region = InlineTable::new();
    region.insert("a", Array::from_iter([r.a[0], r.a[1]]).into());
    region.insert("b_v", r.b_v.into());
    region.insert("v_max", r.v_max.into());
    region.insert("omega_max", r.omega_max.into());
    region.fmt();
    entry["calibration"] = value(cal);
    entry["region"] = value(region);
    let out = doc.to_string();
    let cfg = LabConfig::from_toml(&out).map_err(|e| e.to_string())?;
    cfg.validate()
        .map_err(|e| format!("would no longer be valid: {e}"))?;
    Ok(out)
}

/// Merges `fit` into the file at `path`; returns where the old file was
/// kept.
pub fn apply(path: &Path, fit: &CalibrationFit) -> Result<PathBuf, CalibrateError> {
    let err = |detail: String| CalibrateError::Config {
        path: path.display().to_string(),
        detail,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(format!("cannot read: {e}")))?;
    let merged = merge(&text, fit).map_err(err)?;
    let mut backup = path.as_os_str().to_owned();
    backup.push(".bak");
    let backup = PathBuf::from(backup);
    std::fs::write(&backup, &text).map_err(|e| err(format!("cannot keep a backup: {e}")))?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, merged).map_err(|e| err(format!("cannot write: {e}")))?;
    std::fs::rename(&tmp, path).map_err(|e| err(format!("cannot replace: {e}")))?;
    Ok(backup)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::{Calibration, FeasibilityRegion, RobotKind};

    fn fit_of(robot: &str) -> CalibrationFit {
        let cal = Calibration {
            k_v: 0.000651,
            k_omega: 0.01349,
            m_min: 60,
            m_max: 250,
            swap_wheels: false,
        };
        let region = FeasibilityRegion {
            a: [0.041, -1.9],
            b_v: 0.13,
            v_max: 0.2,
            omega_max: 1.5,
        };
        CalibrationFit {
            robot: robot.into(),
            kind: RobotKind::NonPilot,
            calibration: cal,
            region,
            configured: (cal, region),
            steps: Vec::new(),
            startup: Vec::new(),
            rms: [0.0; 2],
            rms_relative: [0.0; 2],
            notes: Vec::new(),
        }
    }

    #[test]
    fn merge_sets_one_robot_and_keeps_every_comment() {
        let text = std::fs::read_to_string("config/default.toml").unwrap();
        let merged = merge(&text, &fit_of("p13")).unwrap();
        let comments = |s: &str| -> Vec<String> {
            s.lines()
                .filter(|l| l.trim_start().starts_with('#'))
                .map(str::to_string)
                .collect()
        };
        assert_eq!(comments(&merged), comments(&text));
        let before = LabConfig::from_toml(&text).unwrap();
        let after = LabConfig::from_toml(&merged).unwrap();
        let spec = after.robots[2].spec();
        assert_eq!(spec.calibration.k_v, 0.000651);
        assert_eq!(spec.region.a, [0.041, -1.9]);
        // the rest is untouched
        assert_eq!(after.robots[0], before.robots[0]);
        assert_eq!(after.mission, before.mission);
        // merging again replaces, not duplicates
        let twice = merge(&merged, &fit_of("p13")).unwrap();
        assert_eq!(twice.matches("k_omega = ").count(), 1);
    }

    #[test]
    fn merge_refuses_an_unknown_robot_or_a_result_that_is_invalid() {
        let text = std::fs::read_to_string("config/default.toml").unwrap();
        assert!(merge(&text, &fit_of("nobody"))
            .unwrap_err()
            .contains("`nobody`"));
        let mut bad = fit_of("p13");
        bad.region.b_v = 0.01; // below a_v
        assert!(merge(&text, &bad).unwrap_err().contains("robot[2].region"));
    }
}
