//! Rewriting values in an arm config's TOML text, keeping its layout and
//! comments (calibration writes its fits this way).

use crate::arm::ArmConfig;
use crate::error::ConfigError;
use std::path::Path;

/// `text` with each dotted `section.key` set to its value (the line's old
/// comment replaced by `note`), checked by parsing the result.
///
/// # Errors
/// [`ConfigError::Invalid`] naming a key the text does not have (the
/// sections of `config/arm.toml` have unique keys), or any error of the
/// result as an arm config.
pub fn set_values(text: &str, file: &Path, values: &[(&str, f64)], note: &str) -> Result<String, ConfigError> {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    for &(dotted, value) in values {
        let (section, key) = dotted.rsplit_once('.').unwrap_or(("", dotted));
        let mut in_section = section.is_empty();
        let mut done = false;
        for line in &mut lines {
            let trimmed = line.trim_start();
            if trimmed.starts_with('[') {
                in_section = trimmed.trim_end().split('#').next().map(str::trim) == Some(&format!("[{section}]"));
                continue;
            }
            let is_key = trimmed.strip_prefix(key).is_some_and(|rest| rest.trim_start().starts_with('='));
            if in_section && is_key {
                *line = format!("{key} = {value} # {note}");
                done = true;
                break;
            }
        }
        if !done {
            return Err(ConfigError::Invalid { file: file.to_owned(), key: dotted.to_owned(), reason: "no such key in the file".into() });
        }
    }
    let out = lines.join("\n") + "\n";
    ArmConfig::from_toml_str(&out, file)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_set_in_place_and_the_result_is_checked() {
        let file = Path::new("arm.toml");
        let out = set_values(
            crate::EMBEDDED_ARM_TOML,
            file,
            &[("kinematics.model_k_deg_per_deg", 0.118), ("gravity.bending_stiffness_nm_per_rad_per_psi", 3.9)],
            "calibrated",
        )
        .unwrap();
        let c = ArmConfig::from_toml_str(&out, file).unwrap();
        assert_eq!(c.kinematics.model_k_deg_per_deg, 0.118);
        assert_eq!(c.gravity.bending_stiffness_nm_per_rad_per_psi, 3.9);
        assert_eq!(
            c.kinematics.cable_gain_deg_per_deg,
            ArmConfig::embedded_default().kinematics.cable_gain_deg_per_deg,
            "the rest as it was"
        );
        assert_eq!(out.lines().count(), crate::EMBEDDED_ARM_TOML.lines().count());
        let e = set_values(crate::EMBEDDED_ARM_TOML, file, &[("kinematics.no_such_key", 1.0)], "x").unwrap_err();
        assert_eq!(e.key(), Some("kinematics.no_such_key"));
        let e = set_values(crate::EMBEDDED_ARM_TOML, file, &[("kinematics.model_k_deg_per_deg", -1.0)], "x").unwrap_err();
        assert_eq!(e.key(), Some("kinematics.model_k_deg_per_deg"), "an out-of-range fit is refused by name");
    }
}
