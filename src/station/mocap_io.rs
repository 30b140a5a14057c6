//! The mocap's sockets: the stream's (`network.mocap_listen`, joined to
//! Motive's multicast group when configured) and, for NatNet, the command
//! channel to Motive, over which the handshake goes out and its replies
//! (and, with some unicast set-ups, frames) come back. Both are read as one.

use super::{bind_udp, StationError};
use crate::config::LabConfig;
use crate::wire::mocap::MocapKind;
use std::net::SocketAddr;
use tokio::net::UdpSocket;

/// The mocap's sockets of one run.
pub(crate) struct MocapSockets {
    data: UdpSocket,
    /// NatNet: the command socket and Motive's command port.
    command: Option<(UdpSocket, SocketAddr)>,
}

impl MocapSockets {
    /// Binds the stream's socket and, for NatNet, an ephemeral command
    /// socket; joins the multicast group if one is configured.
    pub(crate) async fn open(cfg: &LabConfig) -> Result<Self, StationError> {
        let net = &cfg.network;
        let data = bind_udp(net.mocap_listen).await?;
        if net.mocap != MocapKind::Natnet {
            return Ok(MocapSockets {
                data,
                command: None,
            });
        }
        if let Some(group) = net.natnet.multicast_group {
            let interface = match net.mocap_listen.ip() {
                std::net::IpAddr::V4(ip) => ip,
                std::net::IpAddr::V6(_) => std::net::Ipv4Addr::UNSPECIFIED,
            };
            data.join_multicast_v4(group, interface)
                .map_err(|source| StationError::Bind {
                    addr: net.mocap_listen,
                    source,
                })?;
        }
        let server = net.natnet.server;
        let local: SocketAddr = if server.is_ipv4() {
            SocketAddr::from(([0, 0, 0, 0], 0))
        } else {
            SocketAddr::from((std::net::Ipv6Addr::UNSPECIFIED, 0))
        };
        let command = bind_udp(local).await?;
        Ok(MocapSockets {
            data,
            command: Some((command, server)),
        })
    }

    /// The next datagram from either socket.
    pub(crate) async fn recv(&self, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr)> {
        loop {
            match &self.command {
                None => return self.data.recv_from(buf).await,
                Some((command, _)) => {
                    tokio::select! {
                        r = self.data.readable() => r?,
                        r = command.readable() => r?,
                    }
                    if let Some(got) = self.try_recv(buf) {
                        return Ok(got);
                    }
                }
            }
        }
    }

    /// A datagram already waiting on either socket, if any.
    pub(crate) fn try_recv(&self, buf: &mut [u8]) -> Option<(usize, SocketAddr)> {
        self.data
            .try_recv_from(buf)
            .ok()
            .or_else(|| self.command.as_ref()?.0.try_recv_from(buf).ok())
    }

    /// Sends the source's requests to Motive's command port (a failure is
    /// logged: the request is repeated while it is due).
    pub(crate) async fn send_requests(&self, requests: Vec<Vec<u8>>) {
        let Some((command, server)) = &self.command else {
            return;
        };
        for r in requests {
            if let Err(e) = command.send_to(&r, server).await {
                tracing::debug!("NatNet request to {server} failed: {e}");
            }
        }
    }
}
