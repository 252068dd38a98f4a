//! The robot-side 50 Hz control loop over the same transport. Not written yet: this crate is
//! an empty placeholder so the workspace has the layout of `../shared/DESIGN.md`.
