//! QoS mismatches that keep a remote endpoint from matching one of ours (a reliable
//! subscription and a best-effort publisher, a transient-local subscription and a volatile
//! publisher), found in the discovery data and logged once per pair. DDS drops such pairs
//! silently; without this, a user only sees "no data".

use std::collections::HashSet;
use std::sync::Mutex;

use ros2_client::qos::{Durability, QosProfile, Reliability};
use rustdds::DomainParticipant;
use rustdds::policy;

/// Which end of a topic a local endpoint is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Reader,
    Writer,
}

/// What matching depends on, for one endpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Offer {
    pub reliable: bool,
    /// 0 volatile, 1 transient local, 2 transient, 3 persistent.
    pub durability: u8,
}

impl Offer {
    pub fn of_profile(q: &QosProfile) -> Offer {
        Offer {
            reliable: matches!(q.reliability, Reliability::Reliable { .. }),
            durability: match q.durability {
                Durability::Volatile => 0,
                Durability::TransientLocal => 1,
            },
        }
    }

    /// From discovery data; absent policies take the DDS defaults of `side`.
    fn of_discovered(
        side: Side,
        reliability: Option<policy::Reliability>,
        durability: Option<policy::Durability>,
    ) -> Self {
        let reliable = match reliability {
            Some(policy::Reliability::Reliable { .. }) => true,
            Some(policy::Reliability::BestEffort) => false,
            // DDS defaults: readers best effort, writers reliable.
            None => side == Side::Writer,
        };
        let durability = match durability {
            None | Some(policy::Durability::Volatile) => 0,
            Some(policy::Durability::TransientLocal) => 1,
            Some(policy::Durability::Transient) => 2,
            Some(policy::Durability::Persistent) => 3,
        };
        Offer { reliable, durability }
    }
}

/// Why a reader with `reader` cannot match a writer with `writer`, if it cannot.
pub fn mismatch(reader: Offer, writer: Offer) -> Option<&'static str> {
    if reader.reliable && !writer.reliable {
        Some("the subscription is reliable but the publisher best effort")
    } else if reader.durability > writer.durability {
        Some("the subscription is transient local but the publisher volatile")
    } else {
        None
    }
}

struct Local {
    topic: String,
    side: Side,
    offer: Offer,
}

/// The endpoints of one node and the mismatches already reported.
#[derive(Default)]
pub struct QosWatch {
    locals: Mutex<Vec<Local>>,
    reported: Mutex<HashSet<(String, String)>>,
    lines: Mutex<Vec<String>>,
}

impl QosWatch {
    /// Watches a local endpoint on the DDS topic `dds_topic` (`rt/...`).
    pub fn add(&self, dds_topic: &str, side: Side, profile: &QosProfile) {
        let local = Local { topic: dds_topic.to_string(), side, offer: Offer::of_profile(profile) };
        self.locals.lock().unwrap_or_else(|p| p.into_inner()).push(local);
    }

    /// Compares the local endpoints with what `dp` has discovered; returns (and logs) the
    /// mismatches not reported before.
    pub fn check(&self, dp: &DomainParticipant) -> Vec<String> {
        let locals = self.locals.lock().unwrap_or_else(|p| p.into_inner());
        let mut found = Vec::new();
        for w in dp.discovered_writers() {
            let t = &w.publication_topic_data;
            let remote = Offer::of_discovered(Side::Writer, t.reliability, t.durability);
            for l in locals.iter().filter(|l| l.side == Side::Reader && l.topic == t.topic_name) {
                if let Some(why) = mismatch(l.offer, remote) {
                    found.push((t.topic_name.clone(), format!("{:?}", t.key), why));
                }
            }
        }
        for r in dp.discovered_readers() {
            let t = &r.subscription_topic_data;
            let qos = t.qos();
            let remote = Offer::of_discovered(Side::Reader, qos.reliability(), qos.durability());
            for l in locals.iter().filter(|l| l.side == Side::Writer && l.topic == *t.topic_name()) {
                if let Some(why) = mismatch(remote, l.offer) {
                    found.push((t.topic_name().clone(), format!("{:?}", r.reader_proxy.remote_reader_guid), why));
                }
            }
        }
        let mut reported = self.reported.lock().unwrap_or_else(|p| p.into_inner());
        let mut new = Vec::new();
        for (topic, remote, why) in found {
            if reported.insert((topic.clone(), remote.clone())) {
                let line = format!("QoS mismatch on {topic}: {why}, so they do not match (remote endpoint {remote})");
                tracing::warn!("{line}");
                new.push(line);
            }
        }
        self.lines.lock().unwrap_or_else(|p| p.into_inner()).extend(new.iter().cloned());
        new
    }

    /// Every mismatch reported so far.
    pub fn reported(&self) -> Vec<String> {
        self.lines.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RELIABLE: Offer = Offer { reliable: true, durability: 0 };
    const BEST_EFFORT: Offer = Offer { reliable: false, durability: 0 };
    const LATCHED: Offer = Offer { reliable: true, durability: 1 };

    #[test]
    fn the_ros_2_compatibility_rules() {
        assert_eq!(mismatch(BEST_EFFORT, RELIABLE), None, "best-effort subscribers match everyone");
        assert_eq!(mismatch(RELIABLE, RELIABLE), None);
        assert!(mismatch(RELIABLE, BEST_EFFORT).unwrap().contains("best effort"));
        assert_eq!(mismatch(RELIABLE, LATCHED), None, "volatile subscribers take latched data");
        assert!(mismatch(LATCHED, RELIABLE).unwrap().contains("transient local"));
    }

    #[test]
    fn discovery_defaults_are_the_dds_ones() {
        assert!(Offer::of_discovered(Side::Writer, None, None).reliable);
        assert!(!Offer::of_discovered(Side::Reader, None, None).reliable);
        let latched = Offer::of_discovered(Side::Writer, None, Some(policy::Durability::TransientLocal));
        assert_eq!(latched.durability, 1);
    }
}
