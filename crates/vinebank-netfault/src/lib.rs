//! Network faults on one machine, for the fault tests and `vinebank
//! faults`: [`hosts`] makes hosts as network namespaces joined by veth
//! links that can be cut, healed and made lossy (nftables); [`relay`]
//! delays a link (this machine's kernel has no `netem`). Making namespaces
//! needs root and iproute2; loss needs nftables.

pub mod hosts;
pub mod relay;

pub use hosts::{Hosts, HostsError, sh};
pub use relay::{DelayRelay, LinkDelay};
