//! The files iceoryx2 leaves behind a prefix, and their removal.

use std::path::Path;

/// Where iceoryx2 keeps its files: shared memory and its own directory.
const ROOTS: [&str; 2] = ["/dev/shm", "/tmp/iceoryx2"];

/// Removes every file iceoryx2 made under `prefix` (in `/dev/shm` and
/// `/tmp/iceoryx2`), whether its owner stopped cleanly or was killed;
/// returns how many. For tests and for a host whose bank is down: never
/// call it while a process of that prefix runs.
#[must_use = "the count says whether anything was left behind"]
pub fn remove_prefix_files(prefix: &str) -> usize {
    if prefix.is_empty() {
        return 0;
    }
    ROOTS.iter().map(|root| remove_under(Path::new(root), prefix)).sum()
}

/// Removes the files of `prefix` below `dir`, and the directories left
/// empty by that; returns how many files.
fn remove_under(dir: &Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for e in entries.flatten() {
        let path = e.path();
        let ours = e.file_name().to_string_lossy().starts_with(prefix);
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            let inside = remove_under(&path, prefix);
            removed += inside;
            // Only a directory of this prefix's own, or a node's (named by
            // its id under `nodes/`, it holds that one node's files only)
            // that this walk emptied, and only if now empty: iceoryx2's
            // shared directories stay, or another participant creating a
            // file in one at this moment fails (seen as
            // `PublishSubscribeCreateError(InternalFailure)` in a test
            // beside one that was cleaning up).
            if ours || (inside > 0 && dir.file_name().is_some_and(|n| n == "nodes")) {
                let _ = std::fs::remove_dir(&path);
            }
        } else if ours && std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::remove_under;
    use std::fs;

    #[test]
    fn a_prefix_goes_with_the_node_directories_it_emptied_and_nothing_else() {
        let root = std::env::temp_dir().join(format!("vbt-files-{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        let (mine, other, shared, empty) = (root.join("nodes/101"), root.join("nodes/202"), root.join("services"), root.join("nodes/303"));
        for d in [&mine, &other, &shared, &empty] {
            fs::create_dir_all(d).expect("dir");
        }
        for f in [mine.join("pre_node.details"), mine.join("pre_node.monitor"), shared.join("pre_a.service"), root.join("pre_mgmt")] {
            fs::write(f, b"x").expect("file");
        }
        fs::write(other.join("post_node.details"), b"x").expect("file");

        assert_eq!(remove_under(&root, "pre_"), 4, "every file of the prefix");
        assert!(!mine.exists(), "the node directory it emptied goes");
        assert!(other.join("post_node.details").exists(), "another prefix's node stays");
        assert!(shared.exists(), "a shared directory stays, even emptied: others may be creating files in it");
        assert!(empty.exists(), "an empty directory it did not empty stays (a node being made)");
        assert_eq!(remove_under(&root, "pre_"), 0, "nothing left the second time");
        fs::remove_dir_all(&root).expect("clean up");
    }
}
