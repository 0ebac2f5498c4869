//! `vinebank faults --scenario estop-lossy-link`: the emergency stop
//! pressed and released again and again with `vinebank estop`, timed at
//! the arms and at the tool; and the small helpers its row needs.

use super::Bank;
use anyhow::{Context as _, Result};
use std::path::Path;
use std::time::Duration;
use vinebank_msg::AppleStateKind;

/// The `q` quantile (0..=1) of `v` by the nearest rank (NaN if empty).
pub(super) fn percentile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

/// Writes a secret (mode 0600).
pub(super) fn write_private(path: &Path, text: &str) -> Result<()> {
    use std::io::Write as _;
    let mut open = std::fs::OpenOptions::new();
    open.write(true).create(true).truncate(true);
    std::os::unix::fs::OpenOptionsExt::mode(&mut open, 0o600);
    let mut f = open.open(path).with_context(|| format!("creating {}", path.display()))?;
    writeln!(f, "{text}")?;
    Ok(())
}

/// Presses and releases the stop `n` times with `vinebank estop` (signed
/// with `key`), each released before the next; gives each
/// arm's published -> held (ms, from its status: the control period the
/// stop took effect in, on its own clock, against the press's send time
/// in the tool's audit log) and each press's confirmed round trip (ms, as
/// the tool reports it).
pub(super) fn presses(b: &mut Bank, key: &Path, n: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    b.wait_for(Duration::from_secs(120), "a first pick", |b| b.coordinator().filter(|s| s.count(AppleStateKind::Picked) >= 1))?;
    let audit = b.dir.join("estop-audit.jsonl");
    let (mut held_ms, mut confirmed_ms) = (Vec::new(), Vec::new());
    for i in 0..n {
        b.estop(&audit, None)?;
        let line = std::fs::read_to_string(&audit)?.lines().last().map(str::to_owned).context("the audit log's line")?;
        let entry: serde_json::Value = serde_json::from_str(&line)?;
        let sent_s = entry["sent_s"].as_f64().context("the press's send time")?;
        let last_ms = entry["confirmed_ms"].as_object().map(|m| m.values().filter_map(serde_json::Value::as_f64).fold(0.0, f64::max));
        confirmed_ms.push(last_ms.context("confirmations")?);
        for a in b.arms.clone() {
            let since = b.wait_for(Duration::from_secs(20), "the arm's stop time", |b| b.arm(a).and_then(|s| s.estop_since_s))?;
            held_ms.push((since - sent_s) * 1e3);
        }
        b.estop(&audit, Some(key))?;
        if (i + 1) % 10 == 0 {
            say!(
                "faults: estop-lossy-link: {} presses; held p50 {:.0} ms, max {:.0} ms; confirmed p50 {:.0} ms, max {:.0} ms",
                i + 1,
                percentile(&held_ms, 0.5),
                percentile(&held_ms, 1.0),
                percentile(&confirmed_ms, 0.5),
                percentile(&confirmed_ms, 1.0)
            );
        }
    }
    Ok((held_ms, confirmed_ms))
}
