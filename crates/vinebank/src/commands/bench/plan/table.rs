//! The sweep's table on stdout: one line per policy.

use super::rows::PolicyRow;

/// Prints the table of `rows` under a header naming the sweep.
pub fn print(header: &str, rows: &[PolicyRow]) {
    println!("{header}");
    println!(
        "{:<10} {:>15} {:>15} {:>13} {:>11} {:>8} {:>9} {:>11} {:>14} {:>13} {:>6}",
        "policy",
        "pickable% min/med",
        "reachable% min/med",
        "apples/h med",
        "bound/h",
        "idle %",
        "cycle s",
        "cycle/bound",
        "gap max/med %",
        "replan p50/p99 us",
        "interf"
    );
    for r in rows {
        println!(
            "{:<10} {:>8.1}/{:<8.1} {:>8.1}/{:<8.1} {:>13.0} {:>11.0} {:>8.1} {:>9.2} {:>11.2} {:>7.1}/{:<6.1} {:>7.0}/{:<7.0} {:>6}",
            r.policy,
            100.0 * r.picked_share_of_pickable_min,
            100.0 * r.picked_share_of_pickable_median,
            100.0 * r.picked_share_of_reachable_min,
            100.0 * r.picked_share_of_reachable_median,
            r.apples_per_hour_median,
            r.upper_bound_apples_per_hour_median,
            100.0 * r.arm_idle_share_median,
            r.mean_cycle_s_median,
            r.mean_cycle_bound_ratio_median,
            100.0 * r.gap_to_bound_max,
            100.0 * r.gap_to_bound_median,
            r.replan_p50_us,
            r.replan_p99_us,
            r.interference_violations
        );
    }
    if let (Some(g), Some(best)) = (rows.iter().find(|r| r.policy == "greedy"), rows.iter().find(|r| r.policy == "lookahead")) {
        println!("lookahead / greedy apples per hour (medians): {:.2}x", best.apples_per_hour_median / g.apples_per_hour_median.max(1e-9));
    }
    println!("(replan latencies are timings: the median run's, measured beside the other runs of the sweep)");
}
