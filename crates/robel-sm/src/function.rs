//! The sm-function trait: the lifecycle every actor implements, and the
//! step I/O through which it reads its inputs and publishes its outputs.
//!
//! An sm function never touches the bus directly: before each step the
//! runtime caches the latest sample of each input ([`InputSource`]); what the
//! step publishes goes to an [`OutputSink`] that the runtime writes to
//! iceoryx2. Tests drive a function with [`MemoryIo`] instead.
//!
//! ```
//! use robel_sm::{MemoryIo, SmFunction, StepIo};
//! use robel_sm::data::SpeedRef;
//! struct Stop;
//! impl SmFunction for Stop {
//!     fn step(&mut self, io: &mut StepIo<'_>) -> robel_sm::Result<()> {
//!         io.publish(SpeedRef { stamp_ns: io.now_ns(), ..Default::default() });
//!         Ok(())
//!     }
//! }
//! let mut io = MemoryIo::new();
//! io.step(&mut Stop, 5).unwrap();
//! assert_eq!(io.published::<SpeedRef>().unwrap().stamp_ns, 5);
//! ```

use std::any::Any;
use std::collections::{BTreeMap, BTreeSet};

use crate::data::Datum;
use crate::error::Result;

/// An sm function. Only `step` is required; the other hooks have default bodies.
pub trait SmFunction: Send {
    /// Called when the actor is started (by a modality switch or at launch).
    fn start(&mut self, _now_ns: u64) -> Result<()> {
        Ok(())
    }
    /// One step: read the inputs, publish the outputs.
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()>;
    /// Called when the actor is stopped; it may be started again later.
    fn stop(&mut self, _now_ns: u64) {}
}

impl<F: SmFunction + ?Sized> SmFunction for Box<F> {
    fn start(&mut self, now_ns: u64) -> Result<()> {
        (**self).start(now_ns)
    }
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        (**self).step(io)
    }
    fn stop(&mut self, now_ns: u64) {
        (**self).stop(now_ns)
    }
}

/// Where a step's inputs come from: the latest sample of each datum.
pub trait InputSource {
    /// The latest sample of `datum`, if one was ever received.
    fn latest(&self, datum: &str) -> Option<&dyn Any>;
    /// Whether a sample of `datum` arrived since this actor's previous step.
    fn is_fresh(&self, datum: &str) -> bool;
}

/// Where a step's outputs go.
pub trait OutputSink {
    /// Publishes `value` (a `T: Datum` behind `&dyn Any`) on `datum`.
    fn publish(&mut self, datum: &'static str, value: &dyn Any);
    /// Asks the runtime to run the on-request function `function` once.
    fn request(&mut self, function: &str);
}

/// What a step sees: the time, its inputs, its outputs.
pub struct StepIo<'a> {
    now_ns: u64,
    inputs: &'a dyn InputSource,
    outputs: &'a mut dyn OutputSink,
}

impl<'a> StepIo<'a> {
    pub fn new(now_ns: u64, inputs: &'a dyn InputSource, outputs: &'a mut dyn OutputSink) -> Self {
        Self { now_ns, inputs, outputs }
    }

    /// The clock's time at this step, nanoseconds.
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// The latest sample of `T`, if any.
    pub fn latest<T: Datum>(&self) -> Option<T> {
        self.inputs.latest(T::NAME).and_then(|v| v.downcast_ref::<T>()).copied()
    }

    /// The latest sample of `T` if it arrived since the previous step.
    pub fn fresh<T: Datum>(&self) -> Option<T> {
        if self.inputs.is_fresh(T::NAME) {
            self.latest::<T>()
        } else {
            None
        }
    }

    /// Publishes a sample of `T`.
    pub fn publish<T: Datum>(&mut self, value: T) {
        self.outputs.publish(T::NAME, &value);
    }

    /// Requests one run of an on-request function (e.g. a path planner).
    pub fn request(&mut self, function: &str) {
        self.outputs.request(function);
    }
}

/// An in-memory input cache and output sink, for tests and for tools that
/// drive a function without the bus.
#[derive(Default)]
pub struct MemoryIo {
    latest: BTreeMap<&'static str, Box<dyn Any + Send>>,
    fresh: BTreeSet<&'static str>,
    published: BTreeMap<&'static str, Vec<Box<dyn Any + Send>>>,
    requests: Vec<String>,
}

impl MemoryIo {
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes `value` the latest sample of `T`, fresh for the next step.
    pub fn put<T: Datum>(&mut self, value: T) {
        self.latest.insert(T::NAME, Box::new(value));
        self.fresh.insert(T::NAME);
    }

    /// Runs one step of `f` at `now_ns`; inputs are no longer fresh afterwards.
    pub fn step(&mut self, f: &mut dyn SmFunction, now_ns: u64) -> Result<()> {
        let inputs = MemoryInputs { latest: &self.latest, fresh: &self.fresh };
        let mut sink = MemorySink { published: &mut self.published, requests: &mut self.requests };
        let result = f.step(&mut StepIo::new(now_ns, &inputs, &mut sink));
        self.fresh.clear();
        result
    }

    /// The last sample of `T` published by any step.
    pub fn published<T: Datum>(&self) -> Option<T> {
        self.published.get(T::NAME).and_then(|v| v.last()).and_then(|b| b.downcast_ref::<T>()).copied()
    }

    /// Every sample of `T` published so far, oldest first.
    pub fn all_published<T: Datum>(&self) -> Vec<T> {
        self.published
            .get(T::NAME)
            .map(|v| v.iter().filter_map(|b| b.downcast_ref::<T>()).copied().collect())
            .unwrap_or_default()
    }

    /// Forgets what was published (keeps the inputs).
    pub fn clear_published(&mut self) {
        self.published.clear();
    }

    /// The on-request runs asked for so far, and forgets them.
    pub fn take_requests(&mut self) -> Vec<String> {
        std::mem::take(&mut self.requests)
    }
}

struct MemoryInputs<'a> {
    latest: &'a BTreeMap<&'static str, Box<dyn Any + Send>>,
    fresh: &'a BTreeSet<&'static str>,
}

impl InputSource for MemoryInputs<'_> {
    fn latest(&self, datum: &str) -> Option<&dyn Any> {
        self.latest.get(datum).map(|b| b.as_ref() as &dyn Any)
    }
    fn is_fresh(&self, datum: &str) -> bool {
        self.fresh.contains(datum)
    }
}

struct MemorySink<'a> {
    published: &'a mut BTreeMap<&'static str, Vec<Box<dyn Any + Send>>>,
    requests: &'a mut Vec<String>,
}

impl OutputSink for MemorySink<'_> {
    fn publish(&mut self, datum: &'static str, value: &dyn Any) {
        let boxed = clone_datum(value).expect("published value is a known datum type");
        self.published.entry(datum).or_default().push(boxed);
    }
    fn request(&mut self, function: &str) {
        self.requests.push(function.to_string());
    }
}

/// Copies a type-erased datum value into a box (datum types are `Copy`).
fn clone_datum(value: &dyn Any) -> Option<Box<dyn Any + Send>> {
    macro_rules! try_types {
        ([$($t:ty = $name:literal),*]) => {
            $(if let Some(v) = value.downcast_ref::<$t>() { return Some(Box::new(*v)); })*
        };
    }
    crate::for_each_datum!(try_types!());
    None
}
