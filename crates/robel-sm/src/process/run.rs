//! The run loop of a process actor: open the ports the executive named,
//! say `READY`, then carry out its commands (`START`, `STEP`, `STOP`; a
//! stopped function may be started again) until the process gets SIGTERM
//! or the executive dies.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use super::protocol::{command, command_service, reply_service, status, write_text, StepCommand, StepReply};
use super::ProcessEnv;
use crate::bus::{input_port, output_port, Bus, InputPort, OutputPort, PortInputs, PortSink, Publisher, Subscriber};
use crate::error::{Error, Result};
use crate::function::{SmFunction, StepIo};

static TERMINATED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_sigterm(_: libc::c_int) {
    TERMINATED.store(true, Ordering::SeqCst);
}

/// How often the loop looks at SIGTERM and at its parent while no command comes.
const IDLE_CHECK: Duration = Duration::from_millis(100);

/// Runs the sm function `make` builds as a process actor of the executive
/// that spawned this process (see [`ProcessEnv`] for what it is told);
/// `make` gets the bus node the process uses, for any ports of its own
/// (e.g. a driver's device).
/// Returns when the executive stops it; an error (bad environment, a
/// function that cannot be built, a bus failure) is also printed on stderr,
/// where the executive reads it.
///
/// ```no_run
/// use robel_sm::{process, SmFunction, StepIo};
/// use robel_sm::data::SpeedRef;
/// struct Halt;
/// impl SmFunction for Halt {
///     fn step(&mut self, io: &mut StepIo<'_>) -> robel_sm::Result<()> {
///         io.publish(SpeedRef { stamp_ns: io.now_ns(), ..Default::default() });
///         Ok(())
///     }
/// }
/// fn main() {
///     std::process::exit(match process::run(|_env, _bus| Ok(Halt)) { Ok(()) => 0, Err(_) => 1 });
/// }
/// ```
pub fn run<F: SmFunction>(make: impl FnOnce(&ProcessEnv, &Bus) -> Result<F>) -> Result<()> {
    let result = ProcessEnv::from_env().and_then(|env| {
        let bus = Bus::open(&env.instance, &env.prefix)?;
        let function = make(&env, &bus)?;
        serve(&env, &bus, function)
    });
    if let Err(e) = &result {
        eprintln!("{e}");
    }
    result
}

/// Serves the executive's commands for `function` on `bus` (see [`run`]).
pub fn serve(env: &ProcessEnv, bus: &Bus, mut function: impl SmFunction) -> Result<()> {
    // SAFETY: installs a handler that only stores to an atomic.
    unsafe { libc::signal(libc::SIGTERM, on_sigterm as *const () as libc::sighandler_t) };
    let parent = std::os::unix::process::parent_id();
    let mut ports = Ports::open(bus, env)?;
    let mut commands: Subscriber<StepCommand> = bus.subscriber_on(&command_service(&env.function))?;
    let replies: Publisher<StepReply> = bus.publisher_on(&reply_service(&env.function))?;
    replies.publish(&StepReply { generation: env.generation, status: status::READY, ..Default::default() })?;
    let mut last_sequence = 0;
    loop {
        if TERMINATED.load(Ordering::SeqCst) || std::os::unix::process::parent_id() != parent {
            return Ok(());
        }
        let mut pending = Vec::new();
        commands.drain(|c| pending.push(*c))?;
        if pending.is_empty() {
            commands.wait(IDLE_CHECK);
            continue;
        }
        for c in pending {
            if c.generation != env.generation || c.sequence <= last_sequence {
                continue;
            }
            last_sequence = c.sequence;
            let reply = carry_out(&env.function, &mut function, &mut ports, &c);
            replies.publish(&reply)?;
        }
    }
}

/// Carries out one command and says how it went.
fn carry_out(name: &str, function: &mut impl SmFunction, ports: &mut Ports, c: &StepCommand) -> StepReply {
    let mut reply = StepReply::to(c, status::OK);
    let outcome = catch_unwind(AssertUnwindSafe(|| match c.kind {
        command::START => function.start(c.stamp_ns),
        command::STEP => ports.step(name, function, c.stamp_ns, &mut reply),
        command::STOP => {
            function.stop(c.stamp_ns);
            Ok(())
        }
        other => Err(Error::invalid(format!("unknown command kind {other}"))),
    }));
    let error = match outcome {
        Ok(Ok(())) => None,
        Ok(Err(e)) => Some(e.to_string()),
        Err(payload) => Some(format!(
            "panicked: {}",
            payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a non-string payload".into())
        )),
    };
    if let Some(e) = error {
        reply.status = status::ERROR;
        write_text(&e, &mut reply.message);
    }
    reply
}

/// The function's input and output ports, by the datum names it was given.
struct Ports {
    inputs: Vec<Box<dyn InputPort>>,
    fresh: Vec<bool>,
    outputs: Vec<Box<dyn OutputPort>>,
}

impl Ports {
    fn open(bus: &Bus, env: &ProcessEnv) -> Result<Ports> {
        let inputs = env.needs.iter().map(|d| input_port(bus, d)).collect::<Result<Vec<_>>>()?;
        let outputs = env.produces.iter().map(|d| output_port(bus, d)).collect::<Result<Vec<_>>>()?;
        Ok(Ports { fresh: vec![false; inputs.len()], inputs, outputs })
    }

    fn step(&mut self, name: &str, function: &mut impl SmFunction, now_ns: u64, reply: &mut StepReply) -> Result<()> {
        for (port, fresh) in self.inputs.iter_mut().zip(self.fresh.iter_mut()) {
            *fresh = port.refresh()?;
        }
        let inputs = PortInputs { ports: &self.inputs, fresh: &self.fresh };
        let mut requests = Vec::new();
        let mut sink = PortSink::new(name, &self.outputs, &mut requests);
        let result = function.step(&mut StepIo::new(now_ns, &inputs, &mut sink));
        sink.finish()?;
        for r in &requests {
            if !reply.push_request(r) {
                return Err(Error::actor(name, "asked for more on-request runs in one step than a reply holds"));
            }
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::PrefixGuard;
    use crate::data::{PoseEstimate, SpeedRef};

    /// Publishes a pose (declared) and, when `stray`, a speed reference (not declared).
    struct Localizer {
        stray: bool,
    }
    impl SmFunction for Localizer {
        fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
            io.publish(PoseEstimate { stamp_ns: io.now_ns(), ..Default::default() });
            if self.stray {
                io.publish(SpeedRef::default());
            }
            io.request("m2d");
            Ok(())
        }
    }

    fn env(prefix: &str) -> ProcessEnv {
        ProcessEnv {
            instance: "runloop".into(),
            prefix: prefix.into(),
            function: "loc".into(),
            generation: 1,
            needs: vec![],
            produces: vec!["pose".into()],
            parameters: String::new(),
            devices: vec![],
            world: None,
            seed: 0,
        }
    }

    #[test]
    fn a_step_publishes_what_is_declared_forwards_requests_and_refuses_a_stray_datum() {
        let prefix = format!("robel_sdkrun_{}_", std::process::id());
        let _guard = PrefixGuard(prefix.clone());
        let env = env(&prefix);
        let bus = Bus::open(&env.instance, &prefix).unwrap();
        let mut poses = bus.subscriber::<PoseEstimate>().unwrap();
        let mut ports = Ports::open(&bus, &env).unwrap();
        let step = StepCommand { stamp_ns: 7, sequence: 1, generation: 1, kind: command::STEP, _pad: 0 };
        let reply = carry_out("loc", &mut Localizer { stray: false }, &mut ports, &step);
        assert_eq!((reply.status, reply.sequence), (status::OK, 1));
        assert_eq!(reply.requests().collect::<Vec<_>>(), vec!["m2d"]);
        assert!(poses.refresh().unwrap());
        assert_eq!(poses.latest().unwrap().stamp_ns, 7);
        let reply = carry_out("loc", &mut Localizer { stray: true }, &mut ports, &step);
        assert_eq!(reply.status, status::ERROR);
        assert!(reply.message().contains("\"speed_ref\", which its manifest does not produce"), "{}", reply.message());
    }

    #[test]
    fn a_panicking_step_is_an_error_reply_not_a_dead_process() {
        struct Panics;
        impl SmFunction for Panics {
            fn step(&mut self, _: &mut StepIo<'_>) -> Result<()> {
                panic!("index out of bounds")
            }
        }
        let prefix = format!("robel_sdkpanic_{}_", std::process::id());
        let _guard = PrefixGuard(prefix.clone());
        let env = env(&prefix);
        let bus = Bus::open(&env.instance, &prefix).unwrap();
        let mut ports = Ports::open(&bus, &env).unwrap();
        let step = StepCommand { stamp_ns: 1, sequence: 4, generation: 1, kind: command::STEP, _pad: 0 };
        let reply = carry_out("loc", &mut Panics, &mut ports, &step);
        assert_eq!(reply.status, status::ERROR);
        assert_eq!(reply.message(), "panicked: index out of bounds");
    }
}
