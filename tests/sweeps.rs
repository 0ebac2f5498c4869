//! `vinebank bench plan` as a sweep: the rows are the same whatever the
//! threads, and an interrupted sweep resumes from its CSV to the same rows.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use vinebank_tests::vinebank_bin;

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
