//! `vinebank bench plan` as a sweep: the rows are the same whatever the
//! threads, an interrupted sweep resumes from its CSV to the same rows, and
//! a sweep split over a Ray cluster joins to the rows of a local run.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use vinebank_tests::{hosts, vinebank_bin};

fn small_bank() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/bank-3-small.toml")
}

/// `vinebank bench plan` on the small bank with `args`.
fn plan(args: &[&str], csv: &Path) -> Output {
    Command::new(vinebank_bin())
        .args(["bench", "plan", "--config"])
        .arg(small_bank())
        .args(args)
        .arg("--csv")
        .arg(csv)
        .output()
        .expect("running vinebank")
}

/// The rows of a sweep's CSV without the timing columns, in the sweep's order.
fn outcomes(csv: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(csv).expect("the sweep's CSV");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&i| !header[i].starts_with("timing_")).collect();
    assert!(keep.len() + 3 == header.len(), "three timing columns: {header:?}");
    let index = header.iter().position(|c| *c == "index").expect("an index column");
    let mut rows: Vec<Vec<String>> =
        lines.map(|l| l.split(',').collect::<Vec<_>>()).map(|c| keep.iter().map(|&i| c[i].to_owned()).collect()).collect();
    let at = keep.iter().position(|&i| i == index).expect("the index is kept");
    rows.sort_by_key(|r| r[at].parse::<usize>().expect("an index"));
    (keep.iter().map(|&i| header[i].to_owned()).collect(), rows)
}

fn ok(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{err}");
    err
}

#[test]
fn two_threads_give_the_rows_of_one() {
    let dir = tempfile::tempdir().unwrap();
    let (one, two) = (dir.path().join("one.csv"), dir.path().join("two.csv"));
    let a = plan(&["--policy", "all", "--scenes", "1", "--jobs", "1"], &one);
    let b = plan(&["--policy", "all", "--scenes", "1", "--jobs", "2"], &two);
    assert!(ok(&a).contains("3 runs in") && ok(&b).contains("on 2 threads"), "{}", String::from_utf8_lossy(&b.stderr));
    let (header, rows) = outcomes(&one);
    assert_eq!(outcomes(&two), (header.clone(), rows.clone()), "the rows do not depend on --jobs");
    assert_eq!(rows.len(), 3);
    let policy = header.iter().position(|c| c == "policy").unwrap();
    assert_eq!(rows.iter().map(|r| r[policy].as_str()).collect::<Vec<_>>(), ["greedy", "hungarian", "lookahead"]);
    let picked = header.iter().position(|c| c == "apples_picked").unwrap();
    assert!(rows.iter().all(|r| r[picked].parse::<usize>().unwrap() > 0), "{rows:?}");
    // The table is made from the rows: the same picking figures either way.
    let table = |o: &Output| {
        String::from_utf8_lossy(&o.stdout).lines().filter(|l| l.starts_with("greedy")).map(|l| l[..60].to_owned()).collect::<Vec<_>>()
    };
    assert_eq!(table(&a), table(&b));
}

#[test]
fn an_interrupted_sweep_resumes_to_the_rows_of_a_whole_one() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole.csv");
    let sweep = ["--policy", "greedy", "--scenes", "3", "--first-seed", "7", "--jobs", "1"];
    ok(&plan(&sweep, &whole));
    let (header, rows) = outcomes(&whole);
    assert_eq!(rows.len(), 3);

    // Cut as an interruption would: one run done, the next one's row half written.
    let text = std::fs::read_to_string(&whole).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let cut = dir.path().join("cut.csv");
    std::fs::write(&cut, format!("{}\n{}\n{}", lines[0], lines[1], &lines[2][..lines[2].len() / 2])).unwrap();
    let mut resume = sweep.to_vec();
    resume.push("--resume");
    let err = ok(&plan(&resume, &cut));
    assert!(err.contains("1 of the sweep's 3 runs already done") && err.contains("2 runs in"), "{err}");
    assert_eq!(outcomes(&cut), (header, rows), "the resumed sweep's rows are the whole sweep's");

    // A file of another sweep is refused and left as it was; an existing file is not overwritten.
    let before = std::fs::read_to_string(&cut).unwrap();
    let mut other = resume.clone();
    other[5] = "8";
    let out = plan(&other, &cut);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("another sweep"), "{out:?}");
    let out = plan(&sweep, &cut);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--resume"), "{out:?}");
    assert_eq!(std::fs::read_to_string(&cut).unwrap(), before);
}

#[test]
fn the_parts_of_a_split_sweep_merge_to_the_rows_of_the_whole_one() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = ["--policy", "all", "--scenes", "2", "--first-seed", "20", "--jobs", "1"];
    let whole = dir.path().join("whole.csv");
    ok(&plan(&sweep, &whole));
    let parts: Vec<PathBuf> = (1..=3).map(|i| dir.path().join(format!("part-{i}.csv"))).collect();
    for (i, part) in parts.iter().enumerate() {
        let shard = format!("{}/3", i + 1);
        ok(&plan(&[&sweep[..], &["--shard", &shard]].concat(), part));
        assert_eq!(outcomes(part).1.len(), 2, "six runs dealt over three parts");
    }
    let merged = dir.path().join("merged.csv");
    let merge = |files: &[&PathBuf], csv: &Path| {
        Command::new(vinebank_bin()).args(["bench", "plan", "--merge"]).args(files).arg("--csv").arg(csv).output().expect("vinebank")
    };
    let out = merge(&[&parts[2], &parts[0], &parts[1]], &merged);
    assert!(!ok(&out).contains("warning"), "{out:?}");
    assert_eq!(outcomes(&merged), outcomes(&whole), "the parts' rows are the whole sweep's");
    assert!(String::from_utf8_lossy(&out.stdout).contains("6 runs from 3 files"), "{out:?}");

    // A part left out is named; a part given twice is refused.
    let out = merge(&[&parts[0], &parts[2]], &dir.path().join("some.csv"));
    assert!(ok(&out).contains("warning: 2 runs below the last one are in none of the files"), "{out:?}");
    let out = merge(&[&parts[0], &parts[0]], &dir.path().join("twice.csv"));
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("overlap"), "{out:?}");
}

/// Whether `python3` can import Ray (`.ci/run` installs it).
fn python_with_ray() -> bool {
    Command::new("python3").args(["-c", "import ray"]).output().is_ok_and(|o| o.status.success())
}

/// Every process left in a network namespace, killed when the test ends
/// (pass or fail), before the namespace itself goes.
struct KillAllIn(String);

impl Drop for KillAllIn {
    fn drop(&mut self) {
        let Ok(out) = Command::new("ip").args(["netns", "pids", &self.0]).output() else { return };
        for pid in String::from_utf8_lossy(&out.stdout).split_whitespace() {
            let _ = Command::new("kill").args(["-9", pid]).status();
        }
    }
}

#[test]
fn a_sweep_split_over_a_two_node_ray_cluster_gives_the_rows_of_a_local_run() {
    if !python_with_ray() {
        hosts::skip_unless_ci("python3 with ray is not installed (.ci/run installs it)");
        return;
    }
    // The cluster lives on a host of its own with only a loopback
    // interface: Ray, which avoids 127.0.0.1 when the machine has another
    // address, stays on it there.
    if !hosts::can_make_hosts() {
        return;
    }
    let host = hosts::Hosts::make(&format!("ray{}", std::process::id() % 10_000), &[]).expect("a loopback-only host");
    let ns = host.router().expect("its namespace").to_owned();
    let _reaper = KillAllIn(ns.clone());
    let dir = tempfile::tempdir().unwrap();
    let sweep = ["--policy", "all", "--scenes", "2", "--first-seed", "30"];
    let local_csv = dir.path().join("local.csv");
    let local = plan(&[&sweep[..], &["--jobs", "1"]].concat(), &local_csv);
    ok(&local);

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/python/ray_sweep.py");
    let out_dir = dir.path().join("ray");
    let ray = Command::new("ip")
        .args(["netns", "exec", &ns, "python3"])
        .arg(&script)
        .arg("--vinebank")
        .arg(vinebank_bin())
        .arg("--out")
        .arg(&out_dir)
        .args(["--local-cluster", "2", "--parts", "3", "--", "--config"])
        .arg(small_bank())
        .args(sweep)
        .output()
        .expect("running the Ray driver");
    let log = ok(&ray);
    assert!(log.contains("3 parts on 2 Ray nodes"), "{log}");
    let nodes: std::collections::BTreeSet<&str> =
        log.lines().filter_map(|l| l.split(" runs on node ").nth(1)).filter_map(|r| r.split_whitespace().next()).collect();
    assert_eq!(nodes.len(), 2, "the parts ran on both nodes: {log}");
    assert_eq!(outcomes(&out_dir.join("merged.csv")), outcomes(&local_csv), "the Ray rows are the local run's\n{log}");
    let table = |o: &Output| {
        String::from_utf8_lossy(&o.stdout).lines().filter(|l| l.starts_with("greedy")).map(|l| l[..60].to_owned()).collect::<Vec<_>>()
    };
    assert_eq!(table(&ray), table(&local), "the same table (but its timing columns)");
}
