//! The robot-side 50 Hz control loop over the same transport. Not written yet: this crate is
//! an empty placeholder until the deploy issue (docs/ARCHITECTURE.md, crate map).
