//! Test hosts as network namespaces: a router host joined by one veth
//! link to each leaf host, made by the test (as root) and removed on drop.
//! A leaf's link can be cut and healed, which is how the fault tests make
//! a silent partition (the link goes down: no reset, no FIN, packets just
//! stop, as when a radio drops), or made lossy.

/// Why a command of [`sh`] (an `ip` or `nft` command) failed.
#[derive(Debug, thiserror::Error)]
pub enum HostsError {
    /// The command could not be started (not installed, not permitted).
    #[error("{command}")]
    Spawn {
        /// The command line.
        command: String,
        /// Why it could not start.
        #[source]
        source: std::io::Error,
    },
    /// The command ran and failed.
    #[error("{command}: {stderr}")]
    Failed {
        /// The command line.
        command: String,
        /// How it exited.
        status: std::process::ExitStatus,
        /// What it printed on stderr (trimmed).
        stderr: String,
    },
}

/// Runs a command; `Err` with its stderr if it fails.
///
/// # Errors
/// [`HostsError::Spawn`] if it cannot start; [`HostsError::Failed`] with
/// the command line and what it printed on stderr if it fails.
pub fn sh(args: &[&str]) -> Result<(), HostsError> {
    let command = || args.join(" ");
    let out =
        std::process::Command::new(args[0]).args(&args[1..]).output().map_err(|source| HostsError::Spawn { command: command(), source })?;
    if out.status.success() {
        Ok(())
    } else {
        Err(HostsError::Failed { command: command(), status: out.status, stderr: String::from_utf8_lossy(&out.stderr).trim().to_owned() })
    }
}

/// Why network namespaces cannot be made here (not root, no `ip netns`);
/// `None` when they can.
#[must_use]
pub fn missing_prerequisite() -> Option<&'static str> {
    let euid = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("Uid:")).and_then(|l| l.split_whitespace().nth(2).map(str::to_owned)));
    if euid.as_deref() != Some("0") {
        return Some("making network namespaces needs root (CI runs as root)");
    }
    if sh(&["ip", "netns", "list"]).is_err() {
        return Some("`ip netns` is not available here (install iproute2)");
    }
    None
}

/// A router host (`r`) and leaf hosts, each on its own /24 with the router
/// host at `.1` and the leaf at `.2`; no route between leaves (forwarding
/// is off in a new namespace), so they meet only through a process on the
/// router host.
pub struct Hosts {
    tag: String,
    /// The router host's namespace; `None`: the test's own (root) one.
    router: Option<String>,
    leaves: Vec<String>,
}

impl Hosts {
    /// Makes the router host and one leaf host per name in `leaves` (one
    /// letter each: the names of namespaces and links are short).
    ///
    /// # Errors
    /// The failing `ip` command; what was made is removed on drop.
    pub fn make(tag: &str, leaves: &[&str]) -> Result<Self, HostsError> {
        let router = format!("vb{tag}r");
        sh(&["ip", "netns", "add", &router])?;
        let hosts = Self::join(tag, Some(router.clone()), leaves);
        sh(&["ip", "-n", &router, "link", "set", "lo", "up"])?;
        hosts.link_leaves()
    }

    /// Leaf hosts around the test's own namespace, which plays the router
    /// host: processes started as usual (on 127.0.0.1) meet the leaves'
    /// processes through a router that also listens on the leaves' links.
    ///
    /// # Errors
    /// The failing `ip` command; what was made is removed on drop.
    pub fn around_this_host(tag: &str, leaves: &[&str]) -> Result<Self, HostsError> {
        Self::join(tag, None, leaves).link_leaves()
    }

    fn join(tag: &str, router: Option<String>, leaves: &[&str]) -> Self {
        Self { tag: tag.to_owned(), router, leaves: leaves.iter().map(|l| (*l).to_owned()).collect() }
    }

    fn link_leaves(self) -> Result<Self, HostsError> {
        for (i, leaf) in self.leaves.iter().enumerate() {
            let ns = self.ns_of(leaf);
            sh(&["ip", "netns", "add", &ns])?;
            sh(&["ip", "-n", &ns, "link", "set", "lo", "up"])?;
            let (here, there) = self.link_names(leaf);
            let net = format!("10.231.{}", i + 1);
            self.on_router(&["link", "add", &here, "type", "veth", "peer", "name", &there, "netns", &ns])?;
            self.on_router(&["addr", "add", &format!("{net}.1/24"), "dev", &here])?;
            sh(&["ip", "-n", &ns, "addr", "add", &format!("{net}.2/24"), "dev", &there])?;
            self.on_router(&["link", "set", &here, "up"])?;
            sh(&["ip", "-n", &ns, "link", "set", &there, "up"])?;
        }
        Ok(self)
    }

    /// Runs `ip ARGS` on the router host.
    fn on_router(&self, args: &[&str]) -> Result<(), HostsError> {
        let mut cmd = vec!["ip"];
        if let Some(r) = &self.router {
            cmd.extend(["-n", r.as_str()]);
        }
        cmd.extend(args);
        sh(&cmd)
    }

    fn ns_of(&self, leaf: &str) -> String {
        format!("vb{}{leaf}", self.tag)
    }

    /// The (router side, leaf side) names of `leaf`'s link.
    fn link_names(&self, leaf: &str) -> (String, String) {
        (format!("vb{}r{leaf}", self.tag), format!("vb{}{leaf}r", self.tag))
    }

    /// The router host's namespace (`None`: the test's own).
    #[must_use]
    pub fn router(&self) -> Option<&str> {
        self.router.as_deref()
    }

    /// Leaf `i`'s namespace (in the order given when made).
    #[must_use]
    pub fn leaf(&self, i: usize) -> String {
        self.ns_of(&self.leaves[i])
    }

    /// The router host's address on leaf `i`'s link.
    #[must_use]
    pub fn router_addr(i: usize) -> String {
        format!("10.231.{}.1", i + 1)
    }

    /// Leaf `i`'s own address.
    #[must_use]
    pub fn leaf_addr(i: usize) -> String {
        format!("10.231.{}.2", i + 1)
    }

    /// Cuts leaf `i`'s link at the router's end: from now on nothing
    /// passes either way, and neither side is told.
    ///
    /// # Errors
    /// The failing `ip` command.
    pub fn cut(&self, i: usize) -> Result<(), HostsError> {
        let (here, _) = self.link_names(&self.leaves[i]);
        self.on_router(&["link", "set", &here, "down"])
    }

    /// Heals what [`Self::cut`] cut.
    ///
    /// # Errors
    /// The failing `ip` command.
    pub fn heal(&self, i: usize) -> Result<(), HostsError> {
        let (here, _) = self.link_names(&self.leaves[i]);
        self.on_router(&["link", "set", &here, "up"])
    }

    /// Drops every packet leaf `i` sends on its link, until
    /// [`Self::unmute`]: it still hears the others, they no longer hear it
    /// (a one-way loss; loopback inside the host is spared).
    ///
    /// # Errors
    /// The failing `nft` command (nftables must be installed).
    pub fn mute(&self, i: usize) -> Result<(), HostsError> {
        let ns = self.leaf(i);
        let nft = |rule: &str| sh(&["ip", "netns", "exec", &ns, "nft", rule]);
        nft("add table inet vbmute")?;
        nft("add chain inet vbmute out { type filter hook output priority 0 ; }")?;
        nft("add rule inet vbmute out oifname != \"lo\" drop")
    }

    /// Undoes [`Self::mute`].
    ///
    /// # Errors
    /// The failing `nft` command.
    pub fn unmute(&self, i: usize) -> Result<(), HostsError> {
        sh(&["ip", "netns", "exec", &self.leaf(i), "nft", "delete table inet vbmute"])
    }

    /// Drops `percent` % of the packets leaf `i` sends and of those it
    /// receives on its link, at random (nftables' `numgen random`, in the
    /// leaf's namespace: loopback inside the host is spared).
    ///
    /// # Errors
    /// The failing `nft` command (nftables must be installed).
    pub fn lose(&self, i: usize, percent: u32) -> Result<(), HostsError> {
        let ns = self.leaf(i);
        let nft = |rule: &str| sh(&["ip", "netns", "exec", &ns, "nft", rule]);
        nft("add table inet vbloss")?;
        nft("add chain inet vbloss in { type filter hook input priority 0 ; }")?;
        nft("add chain inet vbloss out { type filter hook output priority 0 ; }")?;
        nft(&format!("add rule inet vbloss in iifname != \"lo\" numgen random mod 100 < {percent} drop"))?;
        nft(&format!("add rule inet vbloss out oifname != \"lo\" numgen random mod 100 < {percent} drop"))
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Each veth pair goes first, by name: deleting one end removes both
        // at once. A namespace's deletion only starts its teardown (the
        // kernel frees it later), and a pair left to go with it is still
        // there when `ip netns del` returns: the next hosts made with the
        // same names then failed with "File exists".
        for leaf in &self.leaves {
            let (here, _) = self.link_names(leaf);
            let _ = self.on_router(&["link", "del", &here]);
            let _ = sh(&["ip", "netns", "del", &self.ns_of(leaf)]);
        }
        if let Some(r) = &self.router {
            let _ = sh(&["ip", "netns", "del", r]);
        }
    }
}
