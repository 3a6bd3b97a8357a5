//! Where recorded messages go: an MCAP file ([`McapOutput`](super::McapOutput))
//! or Foxglove's live WebSocket server ([`LiveOutput`](super::LiveOutput)),
//! both fed by one [`Recorder`](super::Recorder).

use std::collections::BTreeMap;

use foxglove::Schema;

use crate::error::Result;

/// A channel as every output declares it.
#[derive(Debug, Clone)]
pub struct ChannelSpec {
    pub topic: String,
    pub message_encoding: String,
    pub schema: Schema,
    pub metadata: BTreeMap<String, String>,
}

/// One message on a channel.
#[derive(Debug, Clone, Copy)]
pub struct OutMessage<'a> {
    /// The channel, by the order [`Output::add_channel`] was called (0, 1, ...).
    pub channel: usize,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: &'a [u8],
}

/// A destination of recorded messages.
pub trait Output: Send {
    /// Declares the next channel (its index is the number declared before).
    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<()>;
    /// Writes one message.
    fn write(&mut self, message: &OutMessage<'_>) -> Result<()>;
    /// Writes a message that does not change during the run (the map):
    /// once to a file, again now and then to a live server for clients
    /// that connect later.
    fn write_static(&mut self, message: &OutMessage<'_>) -> Result<()> {
        self.write(message)
    }
    /// Completes the output (a file's summary and footer).
    fn finish(self: Box<Self>) -> Result<()>;
}
