//! A bank of `vinebank` processes on one machine, for the integration
//! tests and `vinebank faults`: one harness, so that what the tests check
//! and what the fault table measures run the bank the same way.
//!
//! - [`processes`]: the children of a run, each with its log file, its
//!   iceoryx2 prefix and the run's state folder, stopped and cleaned up
//!   (shared memory included) when the run ends;
//! - [`status`]: a Zenoh client that asks the coordinator and the agents
//!   for their status;
//! - [`wait`]: polling with a deadline (the only waiting a test does);
//! - [`hosts`]: hosts as network namespaces joined by veth links that can
//!   be cut, healed and made lossy (nftables; needs root and iproute2);
//! - [`relay`]: a TCP relay that delays a link (this machine's kernel has
//!   no `netem`);
//! - [`tuning`]: the fault runs' link leases and the harness's polling.

pub mod hosts;
pub mod processes;
pub mod relay;
pub mod status;
pub mod tuning;
pub mod wait;

pub use hosts::{Hosts, HostsError, sh};
pub use processes::{Processes, TestbedError, signal, stop_within};
pub use relay::{DelayRelay, LinkDelay};
pub use status::StatusClient;
pub use wait::poll_until;
