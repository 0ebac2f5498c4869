//! The documentation as a reader meets it: every relative link resolves,
//! nothing points outside the repository or at the issue tracker, and the
//! command-line reference is the binary's own help; and the code keeps
//! ARCHITECTURE's rule on numbers (tuning in a `tuning.rs` per crate).
//!
//! `VINEBANK_BLESS=1 cargo test -p vinebank-tests --test docs` rewrites the reference from
//! the binary after a change to the command line.

use std::path::PathBuf;
use vinebank_tests::vinebank;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().expect("the workspace root")
}

/// README.md, ARCHITECTURE.md and every Markdown page under docs/.
fn pages() -> Vec<PathBuf> {
    let root = root();
    let mut pages = vec![root.join("README.md"), root.join("ARCHITECTURE.md")];
    let mut dirs = vec![root.join("docs")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                pages.push(path);
            }
        }
    }
    pages.sort();
    pages
}

/// The targets of a page's Markdown links and images, `[text](target)`,
/// outside code blocks and code spans.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_block = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_block = !in_block;
            continue;
        }
        if in_block {
            continue;
        }
        // Drop code spans: a link inside backticks is an example, not a link.
        let mut plain = String::new();
        for (i, part) in line.split('`').enumerate() {
            if i % 2 == 0 {
                plain.push_str(part);
            }
        }
        let mut rest = plain.as_str();
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            out.push(after[..end].split_whitespace().next().unwrap_or("").to_owned());
            rest = &after[end..];
        }
    }
    out
}

#[test]
fn every_relative_link_resolves() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("a page");
        for target in link_targets(&text) {
            if target.is_empty() || target.starts_with('#') || target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let file = target.split('#').next().unwrap_or("");
            let resolved = page.parent().expect("a page's folder").join(file);
            checked += 1;
            if !resolved.exists() {
                broken.push(format!("{}: {target}", page.strip_prefix(root()).unwrap_or(&page).display()));
            }
        }
    }
    assert!(checked > 20, "only {checked} relative links found: is the link reader broken?");
    assert!(broken.is_empty(), "links that resolve to nothing:\n{}", broken.join("\n"));
}

#[test]
fn the_docs_stay_inside_the_repository_and_off_the_tracker() {
    let tracker = ["issue 1", "issue 2", "the next issue", "issue notes", "closing note"];
    let mut found = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("a page").to_lowercase();
        let name = page.strip_prefix(root()).unwrap_or(&page).display().to_string();
        if text.contains("../shared") {
            found.push(format!("{name}: points at ../shared"));
        }
        for t in tracker {
            if text.contains(t) {
                found.push(format!("{name}: names the tracker ({t:?})"));
            }
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn the_readme_is_a_front_door() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    let lines = readme.lines().count();
    assert!(lines < 200, "README.md has {lines} lines; it links to docs/ for the rest");
    assert!(readme.contains("docs/README.md"), "README.md does not link the book");
}

/// Where the generated part of the reference starts.
const GENERATED: &str = "<!-- generated below -->";

/// The help of a command, as `vinebank <words> --help` prints it.
fn help(words: &[&str]) -> String {
    let args: Vec<&str> = words.iter().copied().chain(["--help"]).collect();
    let out = vinebank(&args);
    assert!(out.status.success(), "vinebank {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("help is UTF-8")
}

/// The subcommands a help text lists under `Commands:` (but `help`).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_owned)
        .collect()
}

/// The reference: every command's help, top level first, in the order `--help` lists them.
fn cli_reference() -> String {
    let mut out = String::new();
    let mut queue: Vec<Vec<String>> = vec![Vec::new()];
    while let Some(words) = queue.first().cloned() {
        queue.remove(0);
        let refs: Vec<&str> = words.iter().map(String::as_str).collect();
        let text = help(&refs);
        let title = if words.is_empty() { "vinebank".to_owned() } else { format!("vinebank {}", words.join(" ")) };
        out.push_str(&format!("\n## `{title}`\n\n```text\n{}\n```\n", text.trim_end()));
        for sub in subcommands(&text) {
            let mut next = words.clone();
            next.push(sub);
            queue.push(next);
        }
    }
    out
}

#[test]
fn the_cli_reference_is_the_binarys_help() {
    let path = root().join("docs/reference/cli.md");
    let page = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let Some(at) = page.find(GENERATED) else { panic!("{}: no {GENERATED:?} line", path.display()) };
    let generated = cli_reference();
    assert!(generated.contains("## `vinebank bench plan`"), "the reference misses the benchmarks: {generated}");
    let current = &page[at + GENERATED.len()..];
    if std::env::var_os("VINEBANK_BLESS").is_some() {
        std::fs::write(&path, format!("{}{GENERATED}\n{generated}", &page[..at])).expect("writing the reference");
        return;
    }
    assert!(
        current.trim() == generated.trim(),
        "{} drifted from the binary's help: run `VINEBANK_BLESS=1 cargo test -p vinebank-tests --test docs` and commit it",
        path.display()
    );
}

#[test]
fn the_link_reader_sees_links_and_skips_code() {
    let text = "see [a](docs/a.md) and ![img](b.png#x)\n`[not](c.md)`\n```\n[no](d.md)\n```\n[e](https://x.org)";
    assert_eq!(link_targets(text), ["docs/a.md", "b.png#x", "https://x.org"]);
    assert_eq!(subcommands("x\n\nCommands:\n  sim  Simulate\n  help  Print\n\nOptions:\n  -h"), ["sim"]);
}

/// Every `f64` or `Duration` constant of the crates outside their
/// `tuning.rs`, each with why it is not tuning (ARCHITECTURE, invariant 7).
const NOT_TUNING: &[(&str, &str)] = &[
    ("PA_PER_PSI", "a unit"),
    ("GRAVITY_MPS2", "a unit"),
    ("STOP_MATCH_M", "the platform protocol's meaning of a stop"),
    ("MAX_LEASE_S", "the platform protocol's bound on a lease, which every drive enforces"),
    ("JSON_DEFAULT_DIAMETER_M", "the JSON detections format's default"),
    ("MAX_ROW_COORDINATE_M", "a bound on nonsense input"),
    ("MAX_ABS_X_M", "a bound on nonsense input"),
    ("MIN_WEDGE_PITCH_DEG", "a definition: rotation is undefined below it"),
    ("WEDGE_TOLERANCE_DEG", "a numerical tolerance"),
    ("REST_TOLERANCE", "a numerical tolerance"),
    ("TIP_KEY_TOLERANCE", "a numerical tolerance"),
    ("SETTLE_BAND", "the definition of settling the paper's figures use"),
    ("DT", "the paper's specification runs: the arm's 1 kHz"),
    ("HARVEST_GRIPPER_KG", "the paper's specification: its gripper"),
    ("BAND_PITCH_DEG", "the paper's specification: its test pitch"),
    ("DT_S", "a test's fixture (coordinator properties)"),
    ("STOP_SPACING_M", "a test's fixture (coordinator properties)"),
    ("DWELL_S", "a test's fixture (coordinator properties)"),
    ("CAMERA_AHEAD_M", "a test's fixture (coordinator properties)"),
    ("END_X_M", "a test's fixture (coordinator properties)"),
    ("SEGMENT_BOX_MARGIN_M", "an exactness bound, not a choice: far wider than rounding, so the box shortcut changes no answer"),
];

/// The `f64` and `Duration` constants declared at the top of a file, by name.
fn numeric_constants(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|line| {
            let rest = line
                .strip_prefix("pub ")
                .or_else(|| line.split_once(") ").filter(|_| line.starts_with("pub(")).map(|(_, r)| r))
                .unwrap_or(line);
            let (name, ty) = rest.strip_prefix("const ")?.split_once(": ")?;
            (ty.starts_with("f64 =") || ty.starts_with("Duration =")).then(|| name.to_owned())
        })
        .collect()
}

#[test]
fn every_numeric_constant_outside_a_tuning_file_says_why_it_is_not_tuning() {
    let mut found = Vec::new();
    let mut dirs = vec![root().join("crates")];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") && !path.ends_with("tuning.rs") {
                let text = std::fs::read_to_string(&path).expect("a source file");
                found.extend(numeric_constants(&text).into_iter().map(|n| (n, path.clone())));
            }
        }
    }
    let unexplained: Vec<String> =
        found.iter().filter(|(n, _)| !NOT_TUNING.iter().any(|(k, _)| k == n)).map(|(n, p)| format!("{n} in {}", p.display())).collect();
    assert!(unexplained.is_empty(), "tuning constants belong in their crate's tuning.rs (or say why not here): {unexplained:?}");
    let stale: Vec<&str> = NOT_TUNING.iter().map(|(k, _)| *k).filter(|k| !found.iter().any(|(n, _)| n == k)).collect();
    assert!(stale.is_empty(), "no longer in the code: {stale:?}");
}

#[test]
fn the_constant_reader_sees_every_visibility_and_only_numbers() {
    let text = "const A: f64 = 1.0;\npub const B: Duration = Duration::ZERO;\npub(crate) const C: f64 = 2.0;\nconst D: usize = 3;\n    const E: f64 = 4.0;\n";
    assert_eq!(numeric_constants(text), ["A", "B", "C"]);
}
