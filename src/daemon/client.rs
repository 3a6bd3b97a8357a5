//! A client of robeld's command socket (docs/protocol.md): one connection,
//! requests answered in order by id, event lines read as they come. The
//! `robel` subcommands, the tests and other tools talk to the daemon with it.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::Duration;

use serde_json::{json, Value};

use super::protocol::Request;
use crate::error::{Error, Result};

/// A connection to robeld.
pub struct Client {
    reader: BufReader<UnixStream>,
    writer: UnixStream,
    next_id: u64,
}

impl Client {
    /// Connects to the socket at `path`.
    pub fn connect(path: &Path) -> Result<Client> {
        let stream = UnixStream::connect(path).map_err(|e| {
            Error::file(path, format!("cannot connect to robeld: {e} (is it running? `--socket` names another path)"))
        })?;
        let writer = stream.try_clone()?;
        Ok(Client { reader: BufReader::new(stream), writer, next_id: 1 })
    }

    /// Sets how long a read may wait (None: forever).
    pub fn set_timeout(&self, timeout: Option<Duration>) -> Result<()> {
        Ok(self.writer.set_read_timeout(timeout)?)
    }

    /// Sends a typed request and returns its reply (see [`Client::request`]).
    pub fn send(&mut self, request: &Request) -> Result<Value> {
        self.request(serde_json::to_value(request).expect("a request serializes"))
    }

    /// Sends a request written as JSON (an `id` is added; tests use this to
    /// send what no typed request can) and returns its reply, skipping event
    /// lines that arrive before it.
    pub fn request(&mut self, mut request: Value) -> Result<Value> {
        let id = self.next_id;
        self.next_id += 1;
        request["id"] = json!(id);
        let mut line = request.to_string();
        line.push('\n');
        if let Err(e) = self.writer.write_all(line.as_bytes()) {
            // A daemon that refuses the connection replies and closes before
            // reading: its reply is still there to read.
            if !matches!(e.kind(), std::io::ErrorKind::BrokenPipe | std::io::ErrorKind::ConnectionReset) {
                return Err(e.into());
            }
        }
        loop {
            let v = self.read_line()?.ok_or_else(|| Error::invalid("robeld closed the connection"))?;
            if v.get("ok").is_some() && (v.get("id") == Some(&json!(id)) || v.get("id").is_none()) {
                return Ok(v);
            }
        }
    }

    /// The next line the daemon sends, parsed; `None` when it closed.
    pub fn read_line(&mut self) -> Result<Option<Value>> {
        let mut line = String::new();
        if self.reader.read_line(&mut line)? == 0 {
            return Ok(None);
        }
        serde_json::from_str(line.trim_end())
            .map(Some)
            .map_err(|e| Error::invalid(format!("robeld sent invalid JSON: {e}")))
    }
}
