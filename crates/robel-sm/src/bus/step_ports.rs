//! A step's inputs and outputs over type-erased ports: what both the
//! executive's in-process actors and a process actor's run loop hand to
//! [`StepIo`](crate::StepIo).

use std::any::Any;

use super::{InputPort, OutputPort};
use crate::error::{Error, Result};
use crate::function::{InputSource, OutputSink};

/// The latest sample of each input port, and whether it is new since the last step.
pub struct PortInputs<'a> {
    pub ports: &'a [Box<dyn InputPort>],
    /// One per port: a sample arrived since the actor's last step.
    pub fresh: &'a [bool],
}

impl InputSource for PortInputs<'_> {
    fn latest(&self, datum: &str) -> Option<&dyn Any> {
        self.ports.iter().find(|p| p.datum() == datum).and_then(|p| p.latest_any())
    }
    fn is_fresh(&self, datum: &str) -> bool {
        self.ports.iter().zip(self.fresh).any(|(p, f)| *f && p.datum() == datum)
    }
}

/// Publishes on the actor's output ports; a datum it has no port for (one
/// its manifest does not produce) is an error naming the actor.
pub struct PortSink<'a> {
    actor: &'a str,
    ports: &'a [Box<dyn OutputPort>],
    requests: &'a mut Vec<String>,
    error: Option<Error>,
}

impl<'a> PortSink<'a> {
    /// A sink for `actor`'s `ports`; on-request runs it asks for go to `requests`.
    pub fn new(actor: &'a str, ports: &'a [Box<dyn OutputPort>], requests: &'a mut Vec<String>) -> Self {
        PortSink { actor, ports, requests, error: None }
    }

    /// The first publishing error of the step, if any.
    pub fn finish(self) -> Result<()> {
        self.error.map_or(Ok(()), Err)
    }
}

impl OutputSink for PortSink<'_> {
    fn publish(&mut self, datum: &'static str, value: &dyn Any) {
        let result = match self.ports.iter().find(|p| p.datum() == datum) {
            Some(port) => port.publish_any(value),
            None => {
                Err(Error::actor(self.actor, format!("published \"{datum}\", which its manifest does not produce")))
            }
        };
        if let Err(e) = result {
            self.error.get_or_insert(e);
        }
    }
    fn request(&mut self, function: &str) {
        self.requests.push(function.to_string());
    }
}
