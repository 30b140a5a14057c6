//! `puzzleswarm ctl`: one request to a running station's control socket.

use anyhow::{Context, Result};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// `stop` (every robot 0,0 until resume), `resume` or `status`.
    #[arg(value_parser = ["stop", "resume", "status"])]
    request: String,
    /// The lab's TOML file, for the control socket's address.
    #[arg(long, conflicts_with = "address")]
    config: Option<PathBuf>,
    /// The control socket's address (default 127.0.0.1:51050).
    #[arg(long)]
    address: Option<std::net::SocketAddr>,
}

pub fn run(a: Args) -> Result<()> {
    let addr = match (a.config, a.address) {
        (Some(f), _) => {
            puzzleswarm::config::LabConfig::load(&f)?
                .network
                .control_socket
        }
        (None, Some(addr)) => addr,
        (None, None) => puzzleswarm::config::Network::default().control_socket,
    };
    anyhow::ensure!(
        addr.ip().is_loopback(),
        "the control socket must be on localhost, not {addr}"
    );
    let sock = std::net::UdpSocket::bind(if addr.is_ipv4() {
        "127.0.0.1:0"
    } else {
        "[::1]:0"
    })?;
    sock.set_read_timeout(Some(std::time::Duration::from_secs(2)))?;
    sock.send_to(a.request.as_bytes(), addr)?;
    let mut buf = vec![0u8; 65_536];
    let (len, _) = sock.recv_from(&mut buf).with_context(|| {
        format!("no answer from a station at {addr} (is `puzzleswarm run` running?)")
    })?;
    let reply: serde_json::Value = serde_json::from_slice(&buf[..len])?;
    println!("{}", serde_json::to_string_pretty(&reply)?);
    anyhow::ensure!(reply["ok"] == true, "the station refused `{}`", a.request);
    Ok(())
}
