//! The step protocol between the executive and a process actor: two
//! publish-subscribe services per actor, with the bus's usual quality of
//! service and wake-up events.
//!
//! - `robel/<instance>/actor/<function>/command`: [`StepCommand`]s from the
//!   executive (start, step, stop), each with the executive's clock time;
//! - `robel/<instance>/actor/<function>/reply`: [`StepReply`]s from the
//!   process: `READY` once its ports are open, then one reply per command,
//!   with the on-request runs its step asked for and its error, if any.
//!
//! Every command and reply carries the process's *generation* (the
//! executive's spawn count for that function, given to the process in
//! `ROBEL_GENERATION`): a process ignores commands of other generations and
//! the executive ignores replies of other generations, so the history sample
//! a new process receives on subscribing, or a reply of a killed process,
//! is never mistaken for a current one.

use iceoryx2::prelude::ZeroCopySend;

use crate::data::Datum;

/// Kinds of [`StepCommand`].
pub mod command {
    /// Call the function's `start` at `now_ns`.
    pub const START: u32 = 1;
    /// Read the inputs, call `step` at `now_ns`, publish the outputs.
    pub const STEP: u32 = 2;
    /// Call the function's `stop` at `now_ns` and reply; the process stays,
    /// idle, until a `START` or SIGTERM.
    pub const STOP: u32 = 3;
}

/// Statuses of [`StepReply`].
pub mod status {
    /// The process opened its ports and waits for commands (sequence 0).
    pub const READY: u32 = 1;
    /// The command was carried out.
    pub const OK: u32 = 2;
    /// The command failed; `message` says why.
    pub const ERROR: u32 = 3;
}

/// At most this many on-request runs per reply.
pub const MAX_REQUESTS: usize = 4;
/// Bytes of a requested function's name (NUL-padded).
pub const NAME_BYTES: usize = 32;
/// Bytes of an error message (NUL-padded, UTF-8, cut at a character boundary).
pub const MESSAGE_BYTES: usize = 256;

/// A command from the executive to a process actor. 32 bytes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::StepCommand")]
pub struct StepCommand {
    /// The executive's clock time of the command (virtual or real), ns.
    pub stamp_ns: u64,
    /// Increases by one with every command to this process.
    pub sequence: u64,
    pub generation: u64,
    /// One of [`command`].
    pub kind: u32,
    pub _pad: u32,
}

/// A process actor's answer to a command. 416 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::StepReply")]
pub struct StepReply {
    /// The command's `stamp_ns`.
    pub stamp_ns: u64,
    /// The command's `sequence` (0 for `READY`).
    pub sequence: u64,
    pub generation: u64,
    /// One of [`status`].
    pub status: u32,
    /// How many entries of `requests` are used.
    pub request_count: u32,
    /// Names of the on-request functions the step asked to run.
    pub requests: [[u8; NAME_BYTES]; MAX_REQUESTS],
    /// Why the command failed (`ERROR`).
    pub message: [u8; MESSAGE_BYTES],
}

impl Default for StepReply {
    fn default() -> Self {
        StepReply {
            stamp_ns: 0,
            sequence: 0,
            generation: 0,
            status: 0,
            request_count: 0,
            requests: [[0; NAME_BYTES]; MAX_REQUESTS],
            message: [0; MESSAGE_BYTES],
        }
    }
}

impl Datum for StepCommand {
    const NAME: &'static str = "step_command";
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

impl Datum for StepReply {
    const NAME: &'static str = "step_reply";
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

/// The service (under `robel/<instance>/`) of a function's commands.
pub fn command_service(function: &str) -> String {
    format!("actor/{function}/command")
}

/// The service (under `robel/<instance>/`) of a function's replies.
pub fn reply_service(function: &str) -> String {
    format!("actor/{function}/reply")
}

/// Copies `text` into a NUL-padded buffer, cut at a character boundary.
pub fn write_text<const N: usize>(text: &str, out: &mut [u8; N]) {
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    *out = [0; N];
    out[..end].copy_from_slice(&text.as_bytes()[..end]);
}

/// The text of a NUL-padded buffer (invalid UTF-8 replaced).
pub fn read_text(buffer: &[u8]) -> String {
    let end = buffer.iter().position(|&b| b == 0).unwrap_or(buffer.len());
    String::from_utf8_lossy(&buffer[..end]).into_owned()
}

impl StepReply {
    /// A reply to `command` with `status`.
    pub fn to(command: &StepCommand, status: u32) -> StepReply {
        StepReply {
            stamp_ns: command.stamp_ns,
            sequence: command.sequence,
            generation: command.generation,
            status,
            ..Default::default()
        }
    }

    /// Adds an on-request run; false when the reply holds [`MAX_REQUESTS`] already.
    pub fn push_request(&mut self, function: &str) -> bool {
        let i = self.request_count as usize;
        if i >= MAX_REQUESTS {
            return false;
        }
        write_text(function, &mut self.requests[i]);
        self.request_count += 1;
        true
    }

    /// The on-request runs asked for.
    pub fn requests(&self) -> impl Iterator<Item = String> + '_ {
        self.requests.iter().take((self.request_count as usize).min(MAX_REQUESTS)).map(|r| read_text(r))
    }

    /// The error message.
    pub fn message(&self) -> String {
        read_text(&self.message)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layouts_are_the_documented_ones() {
        assert_eq!(std::mem::size_of::<StepCommand>(), 32);
        assert_eq!(std::mem::size_of::<StepReply>(), 32 + MAX_REQUESTS * NAME_BYTES + MESSAGE_BYTES);
        assert_eq!(std::mem::offset_of!(StepReply, requests), 32);
        assert_eq!(std::mem::offset_of!(StepReply, message), 160);
    }

    #[test]
    fn texts_are_cut_at_character_boundaries_and_read_back() {
        let mut reply = StepReply::default();
        assert!(reply.push_request("m2d"));
        assert_eq!(reply.requests().collect::<Vec<_>>(), vec!["m2d"]);
        let long = "é".repeat(200);
        write_text(&long, &mut reply.message);
        let back = reply.message();
        assert_eq!(back.len(), 256);
        assert!(back.chars().all(|c| c == 'é'));
    }
}
