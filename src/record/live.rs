//! The live view: Foxglove's WebSocket server (the SDK's), serving the
//! messages a [`Recorder`](super::Recorder) drains from the bus to Foxglove
//! clients (Foxglove → Open connection → Foxglove WebSocket →
//! `ws://127.0.0.1:8765`). Clients subscribe to the channels they show; a
//! message nobody subscribed to costs nothing but its encoding.

use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServer, WebSocketServerHandle};
use serde::{Deserialize, Serialize};

use super::output::{ChannelSpec, OutMessage, Output};
use crate::error::{Error, Result};

/// How often (log time) a live server repeats the messages that do not change (the map).
pub const STATIC_REPEAT_NS: u64 = 1_000_000_000;

/// `HOST:PORT` of a live server; `what` (a flag or a configuration key) names it in errors.
pub fn parse_listen(what: &str, text: &str) -> Result<SocketAddr> {
    text.trim().parse().map_err(|_| {
        Error::invalid(format!(
            "{what}: expected an IP address and port such as 127.0.0.1:8765 (0 for any free port), found \"{text}\""
        ))
    })
}

/// robeld's `[foxglove]` section: the live view, off unless `listen` is set.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct FoxgloveConfig {
    /// `HOST:PORT` of the live server (e.g. `127.0.0.1:8765`).
    pub listen: Option<String>,
}

impl FoxgloveConfig {
    /// The address to listen on, if any; the error names the key.
    pub fn listen_addr(&self) -> Result<Option<SocketAddr>> {
        self.listen.as_deref().map(|l| parse_listen("key 'foxglove.listen'", l)).transpose()
    }

    /// Checks the address (for `robeld --check-config`).
    pub fn check(&self) -> std::result::Result<(), String> {
        self.listen_addr().map(|_| ()).map_err(|e| match e {
            Error::Invalid(m) => m,
            other => other.to_string(),
        })
    }
}

/// A running Foxglove WebSocket server with its own SDK context.
pub struct LiveServer {
    context: Arc<Context>,
    handle: Option<WebSocketServerHandle>,
    addr: SocketAddr,
}

impl LiveServer {
    /// Listens on `addr` (port 0: a free port, see [`LiveServer::addr`]).
    /// The SDK serves from a tokio runtime of its own.
    pub fn start(addr: SocketAddr) -> Result<LiveServer> {
        let context = Context::new();
        let server = WebSocketServer::new().name("robel").bind(addr.ip().to_string(), addr.port()).context(&context);
        // start_blocking refuses to run inside an async runtime (robeld's): start from a plain thread.
        let handle = std::thread::spawn(move || server.start_blocking())
            .join()
            .map_err(|_| Error::invalid("the Foxglove server panicked while starting"))?
            .map_err(|e| Error::invalid(format!("Foxglove live view on {addr}: {e}")))?;
        let addr = SocketAddr::new(addr.ip(), handle.port());
        Ok(LiveServer { context, handle: Some(handle), addr })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL a Foxglove client opens.
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// An output feeding this server.
    pub fn output(self: &Arc<Self>) -> LiveOutput {
        LiveOutput { server: self.clone(), channels: Vec::new(), statics: Vec::new(), statics_sent_ns: None }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if let Some(h) = self.handle.take() {
            drop(h.stop());
        }
    }
}

/// The channels of one recorder on a live server.
pub struct LiveOutput {
    server: Arc<LiveServer>,
    channels: Vec<Arc<RawChannel>>,
    statics: Vec<(usize, Vec<u8>)>,
    statics_sent_ns: Option<u64>,
}

impl Output for LiveOutput {
    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<()> {
        let channel = self
            .server
            .context
            .channel_builder(spec.topic.as_str())
            .message_encoding(spec.message_encoding.as_str())
            .schema(spec.schema.clone())
            .metadata(spec.metadata.clone())
            .build_raw()
            .map_err(|e| Error::invalid(format!("Foxglove channel \"{}\": {e}", spec.topic)))?;
        self.channels.push(channel);
        Ok(())
    }

    fn write(&mut self, m: &OutMessage<'_>) -> Result<()> {
        let due = self.statics_sent_ns.is_some_and(|t| m.log_time >= t.saturating_add(STATIC_REPEAT_NS));
        if due {
            self.statics_sent_ns = Some(m.log_time);
            for (channel, data) in &self.statics {
                self.channels[*channel].log_with_meta(data, PartialMetadata { log_time: Some(m.log_time) });
            }
        }
        self.channels[m.channel].log_with_meta(m.data, PartialMetadata { log_time: Some(m.log_time) });
        Ok(())
    }

    fn write_static(&mut self, m: &OutMessage<'_>) -> Result<()> {
        self.statics.push((m.channel, m.data.to_vec()));
        self.statics_sent_ns = Some(m.log_time);
        self.write(m)
    }

    fn finish(self: Box<Self>) -> Result<()> {
        for c in &self.channels {
            c.close();
        }
        Ok(())
    }
}
