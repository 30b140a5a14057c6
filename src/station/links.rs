//! The robot links: where wheel command lines go and answers come from.
//!
//! - `udp`: one datagram per command to each robot's `address`; answers come
//!   back to the same socket and are matched by source address.
//! - `tcp-legacy`: the published firmware unchanged. Robots connect to
//!   `tcp_listen` in any order, are identified by their source IP (the host
//!   part of their configured `address`), and may drop and reconnect; the
//!   newest connection of a robot replaces the old one. A robot that is not
//!   connected gets nothing, answers nothing, and so is held by the link
//!   timeout like any silent robot.

use super::{StationError, StationStats};
use crate::config::{LabConfig, Transport};
use crate::drive::WheelCommand;
use crate::wire::command;
use std::net::SocketAddr;
use std::sync::Arc;
use tokio::io::AsyncBufReadExt;
use tokio::net::tcp::OwnedWriteHalf;
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::{mpsc, Mutex};

/// Something that happened on a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkEvent {
    /// Robot k answered with a valid line.
    Answer(usize),
    /// Robot k connected (TCP).
    Connected(usize),
    /// Robot k's connection closed (TCP).
    Disconnected(usize),
    /// A TCP connection from an address of no configured robot was refused.
    Stranger(SocketAddr),
}

enum Inner {
    Udp {
        sock: UdpSocket,
        addrs: Vec<SocketAddr>,
    },
    Tcp {
        writers: Arc<Mutex<Vec<Option<OwnedWriteHalf>>>>,
        /// Answers and connections, from the acceptor's tasks.
        events: mpsc::UnboundedReceiver<LinkEvent>,
    },
}

/// The links to every configured robot.
pub struct RobotLinks {
    inner: Inner,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Drop for RobotLinks {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

impl RobotLinks {
    /// Opens the configured transport.
    pub async fn open(cfg: &LabConfig) -> Result<Self, StationError> {
        let addrs: Vec<SocketAddr> = cfg.robots.iter().map(|r| r.address).collect();
        match cfg.network.transport {
            Transport::Udp => {
                let local: SocketAddr = if addrs.iter().all(|a| a.ip().is_loopback()) {
                    "127.0.0.1:0".parse().unwrap()
                } else {
                    "0.0.0.0:0".parse().unwrap()
                };
                let sock = UdpSocket::bind(local)
                    .await
                    .map_err(|source| StationError::Bind {
                        addr: local,
                        source,
                    })?;
                Ok(RobotLinks {
                    inner: Inner::Udp { sock, addrs },
                    tasks: Vec::new(),
                })
            }
            Transport::TcpLegacy => {
                let listen = cfg.network.tcp_listen;
                let listener =
                    TcpListener::bind(listen)
                        .await
                        .map_err(|source| StationError::Bind {
                            addr: listen,
                            source,
                        })?;
                let (tx, events) = mpsc::unbounded_channel();
                let writers: Arc<Mutex<Vec<Option<OwnedWriteHalf>>>> =
                    Arc::new(Mutex::new((0..addrs.len()).map(|_| None).collect()));
                let acceptor = {
                    let writers = writers.clone();
                    tokio::spawn(async move {
                        while let Ok((stream, peer)) = listener.accept().await {
                            let Some(k) = addrs.iter().position(|a| a.ip() == peer.ip()) else {
                                let _ = tx.send(LinkEvent::Stranger(peer));
                                continue;
                            };
                            let _ = stream.set_nodelay(true);
                            let (read, write) = stream.into_split();
                            writers.lock().await[k] = Some(write);
                            let _ = tx.send(LinkEvent::Connected(k));
                            let tx = tx.clone();
                            tokio::spawn(async move {
                                let mut lines = tokio::io::BufReader::new(read).lines();
                                while let Ok(Some(line)) = lines.next_line().await {
                                    if command::decode(format!("{line}\n").as_bytes()).is_ok() {
                                        let _ = tx.send(LinkEvent::Answer(k));
                                    }
                                }
                                let _ = tx.send(LinkEvent::Disconnected(k));
                            });
                        }
                    })
                };
                Ok(RobotLinks {
                    inner: Inner::Tcp { writers, events },
                    tasks: vec![acceptor],
                })
            }
        }
    }

    /// Sends one command line to each robot (robots not connected get none).
    pub async fn send(&mut self, cmds: &[WheelCommand], stats: &mut StationStats) {
        match &self.inner {
            Inner::Udp { sock, addrs } => {
                for (a, c) in addrs.iter().zip(cmds) {
                    if sock
                        .send_to(command::encode(*c).as_bytes(), a)
                        .await
                        .is_ok()
                    {
                        stats.commands_sent += 1;
                    }
                }
            }
            Inner::Tcp { writers, .. } => {
                let mut w = writers.lock().await;
                for (slot, c) in w.iter_mut().zip(cmds) {
                    if let Some(writer) = slot {
                        let line = command::encode(*c);
                        // Never block the control loop on a slow robot: a
                        // line that does not fit the socket buffer is dropped,
                        // a broken connection is forgotten.
                        match writer.try_write(line.as_bytes()) {
                            Ok(n) if n == line.len() => stats.commands_sent += 1,
                            Ok(_) => {}
                            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                            Err(_) => *slot = None,
                        }
                    }
                }
            }
        }
    }

    /// The next link event (cancel-safe, for `select!`). UDP answers are
    /// read here, on the station's own task: read by a task of their own
    /// and passed on, each of a hundred robots' answers woke the station
    /// from the other core.
    pub async fn next_event(&mut self) -> Option<LinkEvent> {
        match &mut self.inner {
            Inner::Udp { sock, addrs } => {
                let mut buf = [0u8; 64];
                loop {
                    // An error here is one datagram's (an ICMP report of
                    // an earlier send): the socket reads on, after letting
                    // the station's other work run, so that an error that
                    // repeated could not hold up a tick or a stop.
                    let Ok((len, from)) = sock.recv_from(&mut buf).await else {
                        tokio::task::yield_now().await;
                        continue;
                    };
                    if command::decode(&buf[..len]).is_err() {
                        continue;
                    }
                    if let Some(k) = addrs.iter().position(|a| *a == from) {
                        return Some(LinkEvent::Answer(k));
                    }
                }
            }
            Inner::Tcp { events, .. } => events.recv().await,
        }
    }
}
