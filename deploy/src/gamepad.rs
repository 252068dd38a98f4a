//! The operator's gamepad (`operator --gamepad`, through gilrs): the left stick is the ball
//! velocity command, with a dead zone and a linear ramp to the maximum speed; South (A on an Xbox
//! pad) zeroes it, East (B) latches the E-stop, North (Y) switches between the policy and
//! damping. The mapping is plain data in, command out, so it is tested without a pad.

use dribble_core::robot_io::{BUTTON_DAMP, BUTTON_ESTOP};
use gilrs::{Axis, Button, EventType};

/// One input of the pad that the mapping uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PadInput {
    /// A stick or trigger axis moved, to a value in −1…1 (gilrs: stick up and right positive).
    Axis(Axis, f32),
    /// A button went down (true) or up (false).
    Button(Button, bool),
    /// The pad was unplugged: the command falls to zero (deploy's command timeout would too).
    Disconnected,
}

/// The input in a gilrs event, if the mapping uses it.
#[must_use]
pub fn pad_input(event: &EventType) -> Option<PadInput> {
    match *event {
        EventType::AxisChanged(a, v, _) => Some(PadInput::Axis(a, v)),
        EventType::ButtonPressed(b, _) => Some(PadInput::Button(b, true)),
        EventType::ButtonReleased(b, _) => Some(PadInput::Button(b, false)),
        EventType::Disconnected => Some(PadInput::Disconnected),
        _ => None,
    }
}

/// The command the pad's inputs so far make.
#[derive(Debug, Clone)]
pub struct PadMapping {
    /// Stick deflections at or below this count as zero (0 to 0.9).
    pub dead_zone: f32,
    /// The command at full deflection, m/s.
    pub max_speed: f32,
    stick: [f32; 2],
    estop: bool,
    damp: bool,
}

impl PadMapping {
    /// A centred stick, no E-stop, the policy in control.
    #[must_use]
    pub fn new(dead_zone: f32, max_speed: f32) -> Self {
        Self { dead_zone, max_speed, stick: [0.0; 2], estop: false, damp: false }
    }

    /// Takes one input.
    pub fn apply(&mut self, input: PadInput) {
        match input {
            PadInput::Axis(Axis::LeftStickX, v) => self.stick[0] = v,
            PadInput::Axis(Axis::LeftStickY, v) => self.stick[1] = v,
            PadInput::Button(Button::South, true) | PadInput::Disconnected => self.stick = [0.0; 2],
            PadInput::Button(Button::East, true) => self.estop = true,
            PadInput::Button(Button::North, true) => self.damp = !self.damp,
            _ => {}
        }
    }

    /// The ball velocity command (vx forward, vy left, m/s) and the `BUTTON_*` bits: the stick
    /// past the dead zone, rescaled so the command rises from 0 at its edge to `max_speed` at
    /// full deflection (stick up → +vx, stick left → +vy). Zero once the E-stop is latched.
    #[must_use]
    pub fn command(&self) -> ([f32; 2], u32) {
        let buttons = if self.estop { BUTTON_ESTOP } else { 0 } | if self.damp { BUTTON_DAMP } else { 0 };
        if self.estop {
            return ([0.0; 2], buttons);
        }
        let shape = |v: f32| {
            let v = v.clamp(-1.0, 1.0);
            if v.abs() <= self.dead_zone {
                0.0
            } else {
                v.signum() * (v.abs() - self.dead_zone) / (1.0 - self.dead_zone)
            }
        };
        ([shape(self.stick[1]) * self.max_speed, -shape(self.stick[0]) * self.max_speed], buttons)
    }

    /// Whether the E-stop is latched (the operator then exits after sending it).
    #[must_use]
    pub fn estopped(&self) -> bool {
        self.estop
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f32; 2], b: [f32; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6
    }

    #[test]
    fn the_left_stick_is_the_command_past_the_dead_zone_scaled_to_the_max_speed() {
        let mut m = PadMapping::new(0.1, 1.2);
        m.apply(PadInput::Axis(Axis::LeftStickY, 1.0));
        m.apply(PadInput::Axis(Axis::LeftStickX, 0.08));
        assert!(close(m.command().0, [1.2, 0.0]), "{:?}", m.command());
        // Half-way past the dead zone: (0.55 − 0.1) / 0.9 = 0.5 of the speed; stick right → −vy.
        m.apply(PadInput::Axis(Axis::LeftStickY, -0.55));
        m.apply(PadInput::Axis(Axis::LeftStickX, 0.55));
        assert!(close(m.command().0, [-0.6, -0.6]), "{:?}", m.command());
        // Just inside the dead zone is zero; beyond ±1 is clamped.
        m.apply(PadInput::Axis(Axis::LeftStickY, 0.1));
        m.apply(PadInput::Axis(Axis::LeftStickX, -3.0));
        assert!(close(m.command().0, [0.0, 1.2]), "{:?}", m.command());
        // The right stick and the triggers do nothing.
        m.apply(PadInput::Axis(Axis::RightStickY, 1.0));
        assert!(close(m.command().0, [0.0, 1.2]));
        assert_eq!(m.command().1, 0);
    }

    #[test]
    fn south_zeroes_east_latches_the_e_stop_north_toggles_damping() {
        let mut m = PadMapping::new(0.1, 1.0);
        m.apply(PadInput::Axis(Axis::LeftStickY, 1.0));
        m.apply(PadInput::Button(Button::South, true));
        assert!(close(m.command().0, [0.0, 0.0]));
        m.apply(PadInput::Button(Button::North, true));
        assert_eq!(m.command().1, BUTTON_DAMP);
        m.apply(PadInput::Button(Button::North, false));
        assert_eq!(m.command().1, BUTTON_DAMP, "a release does not toggle");
        m.apply(PadInput::Button(Button::North, true));
        assert_eq!(m.command().1, 0);
        m.apply(PadInput::Axis(Axis::LeftStickY, 1.0));
        m.apply(PadInput::Button(Button::East, true));
        m.apply(PadInput::Button(Button::East, false));
        assert_eq!(m.command(), ([0.0, 0.0], BUTTON_ESTOP), "latched: zero command, E-stop held");
        assert!(m.estopped());
        m.apply(PadInput::Axis(Axis::LeftStickY, 1.0));
        assert_eq!(m.command(), ([0.0, 0.0], BUTTON_ESTOP), "nothing unlatches it");
    }

    #[test]
    fn an_unplugged_pad_zeroes_the_command_and_other_events_are_ignored() {
        let mut m = PadMapping::new(0.0, 1.0);
        m.apply(PadInput::Axis(Axis::LeftStickY, 0.5));
        assert!(close(m.command().0, [0.5, 0.0]));
        assert_eq!(pad_input(&EventType::Disconnected), Some(PadInput::Disconnected));
        m.apply(PadInput::Disconnected);
        assert!(close(m.command().0, [0.0, 0.0]));
        assert_eq!(pad_input(&EventType::Connected), None);
        assert_eq!(pad_input(&EventType::Dropped), None);
    }
}
