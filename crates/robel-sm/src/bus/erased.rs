//! Type-erased ports, so the runtime can wire an actor from the datum names
//! in its manifest: each datum name maps to exactly one message type.

use std::any::Any;
use std::os::fd::RawFd;

use iceoryx2::prelude::FileDescriptorBased;

use super::{Bus, Publisher, Subscriber};
use crate::data::*;
use crate::error::{Error, Result};

/// A subscriber whose message type is known only at run time.
pub trait InputPort: Send {
    fn datum(&self) -> &'static str;
    /// Drains new samples; true if any arrived.
    fn refresh(&mut self) -> Result<bool>;
    /// The latest sample, as `&T` behind `&dyn Any`.
    fn latest_any(&self) -> Option<&dyn Any>;
    /// The file descriptor that becomes readable when a sample is published.
    fn wakeup_fd(&self) -> RawFd;
    fn drain_wakeups(&self);
}

/// A publisher whose message type is known only at run time.
pub trait OutputPort: Send {
    fn datum(&self) -> &'static str;
    /// Publishes `value`, which must be the port's message type.
    fn publish_any(&self, value: &dyn Any) -> Result<()>;
}

impl<T: Datum> InputPort for Subscriber<T> {
    fn datum(&self) -> &'static str {
        T::NAME
    }
    fn refresh(&mut self) -> Result<bool> {
        Subscriber::refresh(self)
    }
    fn latest_any(&self) -> Option<&dyn Any> {
        self.latest().map(|v| v as &dyn Any)
    }
    fn wakeup_fd(&self) -> RawFd {
        // SAFETY: the descriptor is only read (polled), never closed, and the
        // listener owning it lives as long as this port.
        unsafe { self.listener().file_descriptor().native_handle() }
    }
    fn drain_wakeups(&self) {
        Subscriber::drain_wakeups(self)
    }
}

impl<T: Datum> OutputPort for Publisher<T> {
    fn datum(&self) -> &'static str {
        T::NAME
    }
    fn publish_any(&self, value: &dyn Any) -> Result<()> {
        let v = value
            .downcast_ref::<T>()
            .ok_or_else(|| Error::Bus(format!("a value of another type was published on \"{}\"", T::NAME)))?;
        self.publish(v)
    }
}

/// `make::<T>(bus)` for the message type `T` whose datum name is `name`.
macro_rules! by_datum_name {
    ($name:expr, $bus:expr, $make:ident, [$($t:ty = $n:literal),*]) => {
        match $name {
            $($n => Some($make::<$t>($bus)),)*
            _ => None,
        }
    };
}

fn make_input<T: Datum>(bus: &Bus) -> Result<Box<dyn InputPort>> {
    Ok(Box::new(bus.subscriber::<T>()?))
}

fn make_output<T: Datum>(bus: &Bus) -> Result<Box<dyn OutputPort>> {
    Ok(Box::new(bus.publisher::<T>()?))
}

fn unknown(datum: &str) -> Error {
    Error::invalid(format!("datum \"{datum}\" has no message type (known: {})", DATUM_NAMES.join(", ")))
}

/// A subscriber for the datum named `datum`.
pub fn input_port(bus: &Bus, datum: &str) -> Result<Box<dyn InputPort>> {
    crate::for_each_datum!(by_datum_name!(datum, bus, make_input,)).ok_or_else(|| unknown(datum))?
}

/// A publisher for the datum named `datum`.
pub fn output_port(bus: &Bus, datum: &str) -> Result<Box<dyn OutputPort>> {
    crate::for_each_datum!(by_datum_name!(datum, bus, make_output,)).ok_or_else(|| unknown(datum))?
}
