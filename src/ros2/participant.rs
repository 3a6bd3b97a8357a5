//! The DDS participant of the bridge, built by hand and handed to
//! `ros2_client::Context::from_domain_participant`, so that the ROS 2
//! environment's discovery range holds: `localhost` restricts the
//! participant to the loopback interface and announces it to the
//! well-known discovery ports of 127.0.0.1 (RustDDS's same-host loopback),
//! which finds other participants on the machine without multicast;
//! `subnet` is RustDDS's default (multicast on every interface).

use std::net::{IpAddr, Ipv4Addr};

use rustdds::{DomainParticipant, DomainParticipantBuilder};

use crate::error::{Error, Result};

use super::config::DiscoveryRange;

/// A participant of `domain` discovering peers in `range`.
pub fn participant(domain: u16, range: DiscoveryRange) -> Result<DomainParticipant> {
    let builder = DomainParticipantBuilder::new(domain);
    let builder = match range {
        DiscoveryRange::Subnet => builder,
        DiscoveryRange::Localhost => {
            builder.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]).same_host_loopback(true)
        }
    };
    builder
        .build()
        .map_err(|e| Error::invalid(format!("ros2: cannot create a DDS participant in domain {domain}: {e}")))
}

/// The range as ROS 2 names it.
pub fn range_name(range: DiscoveryRange) -> &'static str {
    match range {
        DiscoveryRange::Subnet => "subnet",
        DiscoveryRange::Localhost => "localhost",
    }
}
