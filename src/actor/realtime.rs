//! Real-time execution of actors.
