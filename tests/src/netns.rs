//! The host side of a host–target test in a network namespace of its own, joined to the
//! target's by a veth pair (10.x.y.1 target, 10.x.y.2 host), where the machine allows it
//! (root, `ip netns`); otherwise loopback, said on stderr. Removed on drop.

use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

static NEXT: AtomicU32 = AtomicU32::new(0);

/// Where the host side runs.
#[derive(Debug)]
pub struct HostNet {
    /// The namespace (none: loopback).
    pub ns: Option<String>,
    /// The target's address as the host reaches it.
    pub target_ip: String,
    /// The host side's own address, as the target reaches it (loopback: 127.0.0.1).
    pub host_ip: String,
    veth: Option<String>,
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success())
}

impl HostNet {
    /// A fresh namespace and veth pair, or loopback when the machine refuses.
    pub fn new() -> Self {
        let i = NEXT.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let (ns, veth, peer) = (
            format!("st{}n{i}", pid % 100_000),
            format!("st{}t{i}", pid % 100_000),
            format!("st{}h{i}", pid % 100_000),
        );
        let net = format!("10.{}.{}", 100 + i % 100, pid % 250);
        let (t, h) = (format!("{net}.1"), format!("{net}.2"));
        let ok = ip(&["netns", "add", &ns])
            && ip(&["link", "add", &veth, "type", "veth", "peer", "name", &peer])
            && ip(&["link", "set", &peer, "netns", &ns])
            && ip(&["addr", "add", &format!("{t}/24"), "dev", &veth])
            && ip(&["link", "set", &veth, "up"])
            && ip(&[
                "netns",
                "exec",
                &ns,
                "ip",
                "addr",
                "add",
                &format!("{h}/24"),
                "dev",
                &peer,
            ])
            && ip(&["netns", "exec", &ns, "ip", "link", "set", &peer, "up"])
            && ip(&["netns", "exec", &ns, "ip", "link", "set", "lo", "up"]);
        if ok {
            eprintln!("host side in network namespace {ns} ({h}), target at {t}");
            Self {
                ns: Some(ns),
                target_ip: t,
                host_ip: h,
                veth: Some(veth),
            }
        } else {
            let _ = ip(&["link", "del", &veth]);
            let _ = ip(&["netns", "del", &ns]);
            eprintln!("no network namespace here: the host side runs on loopback");
            Self {
                ns: None,
                target_ip: "127.0.0.1".into(),
                host_ip: "127.0.0.1".into(),
                veth: None,
            }
        }
    }

    /// `program` run on the host side (`ip netns exec NS program`, which keeps the pid).
    pub fn command(&self, program: &std::path::Path) -> Command {
        match &self.ns {
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns]).arg(program);
                c
            }
            None => Command::new(program),
        }
    }
}

impl Default for HostNet {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for HostNet {
    fn drop(&mut self) {
        if let Some(v) = &self.veth {
            let _ = ip(&["link", "del", v]);
        }
        if let Some(ns) = &self.ns {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}
