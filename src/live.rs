//! The live view: the station's channels served over Foxglove's WebSocket
//! protocol (`foxglove.sdk.v1`, by the Foxglove SDK) while a run happens.
//!
//! - **Channels**: exactly the recording's (`record::Topic`), with the same
//!   JSON schemas and messages, so a Foxglove layout made for a recording
//!   works live and the other way round (`docs/foxglove-layout.json`).
//! - **Operator controls**: the services `/operator/stop` and
//!   `/operator/resume` take the same path as `puzzleswarm ctl stop|resume`
//!   (a request to the station's loop, which stops every robot at once; a
//!   stop always wins); parameters can be read (the run's configuration,
//!   flattened to dotted keys such as `control.align.k_rho`), not written.
//! - **Never in the way of a tick**: publishing queues a message per client
//!   and returns; a slow or vanished client loses its oldest messages
//!   (`BACKLOG` per client), never the station's time.
//! - **Loopback only** unless the configuration says `live.allow_remote`.

use crate::record::Topic;
use foxglove::websocket::service::{Service, ServiceSchema};
use foxglove::websocket::{
    AnyClient, Capability, GetParametersResponder, Parameter, ParameterHandler, ParameterValue,
    SetParametersResponder,
};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::net::SocketAddr;
use std::sync::Arc;
use thiserror::Error;

/// Messages kept per client before the oldest are dropped.
pub const BACKLOG: usize = 1024;

/// The longest the end of a run waits for live-view clients to close.
pub const STOP_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

/// What an operator asked for from the live view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorRequest {
    /// Stop every robot and hold them (as `ctl stop`).
    Stop,
    /// End an operator stop (as `ctl resume`).
    Resume,
}

/// Why the live view did not start.
#[derive(Debug, Error)]
#[error("cannot serve the live view on {addr}: {reason}")]
pub struct LiveError {
    /// The address asked for.
    pub addr: SocketAddr,
    /// The SDK's reason.
    pub reason: String,
}

/// A running live view.
pub struct LiveView {
    /// The channels' context: the server holds it weakly, so it lives here.
    _context: Arc<Context>,
    /// Taken by [`stop`](Self::stop).
    handle: std::sync::Mutex<Option<foxglove::WebSocketServerHandle>>,
    channels: Vec<(Topic, Arc<RawChannel>)>,
    addr: SocketAddr,
}

/// Read-only parameters: the configuration's values.
struct ReadOnly(Vec<Parameter>);

impl ParameterHandler for ReadOnly {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        let wanted = |p: &&Parameter| names.is_empty() || names.contains(&p.name);
        responder.respond(self.0.iter().filter(wanted).cloned().collect());
    }

    fn set(
        &self,
        _client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        tracing::warn!(
            "live view: refused to set {} parameter(s): parameters are read-only while a run goes",
            parameters.len()
        );
        responder.respond(Vec::new());
    }
}

/// `value`'s leaves as parameters named by their dotted path (arrays of
/// plain values stay one parameter).
pub fn flatten(prefix: &str, value: &serde_json::Value, out: &mut Vec<Parameter>) {
    use serde_json::Value;
    let leaf = |v: &Value| -> Option<ParameterValue> {
        match v {
            Value::Bool(b) => Some(ParameterValue::Bool(*b)),
            Value::Number(n) => n.as_f64().map(ParameterValue::Float64),
            Value::String(s) => Some(ParameterValue::String(s.clone())),
            _ => None,
        }
    };
    match value {
        Value::Object(m) => {
            for (k, v) in m {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, out);
            }
        }
        Value::Array(a) if a.iter().all(|v| leaf(v).is_some()) => out.push(Parameter {
            name: prefix.to_string(),
            r#type: None,
            value: Some(ParameterValue::Array(a.iter().filter_map(leaf).collect())),
        }),
        Value::Array(a) => {
            for (k, v) in a.iter().enumerate() {
                flatten(&format!("{prefix}[{k}]"), v, out);
            }
        }
        v => {
            if let Some(l) = leaf(v) {
                out.push(Parameter {
                    name: prefix.to_string(),
                    r#type: None,
                    value: Some(l),
                });
            }
        }
    }
}

impl LiveView {
    /// Serves the live view on `addr` (port 0: any free port). `config` is
    /// offered as read-only parameters; operator requests go to `operator`
    /// (without one, no operator services are offered: the sim lab's view).
    pub async fn start(
        addr: SocketAddr,
        config: &serde_json::Value,
        operator: Option<tokio::sync::mpsc::UnboundedSender<OperatorRequest>>,
    ) -> Result<LiveView, LiveError> {
        let err = |reason: String| LiveError { addr, reason };
        let ctx = Context::new();
        let mut channels = Vec::new();
        for topic in Topic::ALL {
            let schema = serde_json::to_vec(&topic.schema()).map_err(|e| err(e.to_string()))?;
            let channel = ChannelBuilder::new(topic.name())
                .context(&ctx)
                .message_encoding("json")
                .schema(Schema::new(topic.schema_name(), "jsonschema", schema))
                .build_raw()
                .map_err(|e| err(e.to_string()))?;
            channels.push((topic, channel));
        }
        let service = |tx: &tokio::sync::mpsc::UnboundedSender<OperatorRequest>,
                       name: &str,
                       request: OperatorRequest| {
            let tx = tx.clone();
            let reply = format!(
                r#"{{"ok":true,"stopped":{}}}"#,
                request == OperatorRequest::Stop
            );
            Service::builder(name, ServiceSchema::new("puzzleswarm.Operator")).handler_fn(
                move |_req| match tx.send(request) {
                    Ok(()) => Ok(reply.clone().into_bytes()),
                    Err(_) => Err("the run has ended".to_string()),
                },
            )
        };
        let mut parameters = Vec::new();
        flatten("", config, &mut parameters);
        let mut server = WebSocketServer::new()
            .name("puzzleswarm")
            .bind(addr.ip().to_string(), addr.port())
            .context(&ctx)
            .supported_encodings(["json"]);
        server = match &operator {
            Some(tx) => server
                .capabilities([Capability::Parameters, Capability::Services])
                .services([
                    service(tx, "/operator/stop", OperatorRequest::Stop),
                    service(tx, "/operator/resume", OperatorRequest::Resume),
                ]),
            None => server.capabilities([Capability::Parameters]),
        };
        let handle = server
            .parameter_handler(Arc::new(ReadOnly(parameters)))
            .message_backlog_size(BACKLOG)
            .start()
            .await
            .map_err(|e| err(e.to_string()))?;
        let addr = SocketAddr::new(addr.ip(), handle.port());
        Ok(LiveView {
            _context: ctx,
            handle: std::sync::Mutex::new(Some(handle)),
            channels,
            addr,
        })
    }

    /// The address served (its port resolved).
    pub fn address(&self) -> SocketAddr {
        self.addr
    }

    /// Whether a client subscribes to `topic` (nothing needs serialising
    /// for the live view otherwise).
    pub fn wants(&self, topic: Topic) -> bool {
        self.channels
            .iter()
            .any(|(t, c)| *t == topic && c.has_sinks())
    }

    /// Publishes one message (JSON bytes) on `topic` at `log_time_ns`
    /// (ns since the Unix epoch). Never blocks.
    pub fn publish(&self, topic: Topic, log_time_ns: u64, json: &[u8]) {
        if let Some((_, c)) = self.channels.iter().find(|(t, _)| *t == topic) {
            c.log_with_meta(
                json,
                PartialMetadata {
                    log_time: Some(log_time_ns),
                },
            );
        }
    }

    /// Stops serving: connected clients are closed, waiting at most
    /// [`STOP_WAIT`] for them (a client that stopped reading never
    /// finishes its close; it is left behind).
    pub async fn stop(&self) {
        let Some(handle) = self.handle.lock().ok().and_then(|mut h| h.take()) else {
            return;
        };
        if tokio::time::timeout(STOP_WAIT, handle.stop().wait())
            .await
            .is_err()
        {
            tracing::warn!("live view: a client did not close within {STOP_WAIT:?}; left behind");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configuration_flattens_to_dotted_parameters() {
        let v = serde_json::json!({
            "control": {"align": {"k_rho": 1.5}, "startup": {"enabled": true}},
            "goal": {"shape": "mesh:2,2"},
            "safety": {"arena": [[-1.0, -1.0], [1.0, 1.0]]},
            "robot": [{"name": "p11"}],
            "none": null
        });
        let mut out = Vec::new();
        flatten("", &v, &mut out);
        let get = |n: &str| {
            out.iter()
                .find(|p| p.name == n)
                .and_then(|p| p.value.clone())
        };
        assert_eq!(
            get("control.align.k_rho"),
            Some(ParameterValue::Float64(1.5))
        );
        assert_eq!(
            get("control.startup.enabled"),
            Some(ParameterValue::Bool(true))
        );
        assert_eq!(
            get("goal.shape"),
            Some(ParameterValue::String("mesh:2,2".into()))
        );
        assert_eq!(
            get("robot[0].name"),
            Some(ParameterValue::String("p11".into()))
        );
        assert!(get("safety.arena[0]").is_some());
        assert!(get("none").is_none());
    }
}
