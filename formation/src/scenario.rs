//! Leader scenarios: the leader's commanded twist as a function of time.
//!
//! The leader drives open loop from the origin, heading along +x, at the
//! paper's reference speed [`CRUISE_SPEED`] (the speed the error model of
//! `specs/unicycle_*.json` is linearised at), except where a scenario says
//! otherwise.

use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

use crate::robot::Twist;

/// Cruise speed of the leader, m/s: the reference speed v_ref = 0.3 m/s of
/// the controllers' error model.
pub const CRUISE_SPEED: f64 = 0.3;
/// Radius of the circle scenario, m.
pub const CIRCLE_RADIUS: f64 = 4.0;
/// Radius of each lobe of the figure-eight scenario, m.
pub const EIGHT_RADIUS: f64 = 3.0;
/// Heading amplitude of the sinusoid scenario, rad (the path swings ±30°).
pub const SINE_HEADING_AMPLITUDE: f64 = PI / 6.0;
/// Period of the sinusoid scenario's heading, s (a wavelength of 6 m at 0.3 m/s).
pub const SINE_PERIOD: f64 = 20.0;
/// Stop-and-go: seconds cruising, braking, standing, accelerating, in a cycle.
pub const STOP_AND_GO_PHASES: [f64; 4] = [10.0, 4.0, 4.0, 4.0];

/// A leader scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// A straight line at cruise speed.
    Straight,
    /// One lap of a circle of radius [`CIRCLE_RADIUS`], counter-clockwise.
    Circle,
    /// Two tangent circles of radius [`EIGHT_RADIUS`], left lobe then right
    /// lobe (the curvature jumps from +1/R to −1/R at the crossing).
    FigureEight,
    /// A sinusoidal path: heading θ(t) = A sin(2πt/T).
    Sinusoid,
    /// A straight line with a stop-and-go speed profile (ramps between
    /// cruise speed and standstill).
    StopAndGo,
}

impl Scenario {
    /// All scenarios, in the order the tests and reports use.
    pub const ALL: [Scenario; 5] = [
        Scenario::Straight,
        Scenario::Circle,
        Scenario::FigureEight,
        Scenario::Sinusoid,
        Scenario::StopAndGo,
    ];

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Straight => "straight",
            Scenario::Circle => "circle",
            Scenario::FigureEight => "figure-eight",
            Scenario::Sinusoid => "sinusoid",
            Scenario::StopAndGo => "stop-and-go",
        }
    }

    /// The name with underscores for hyphens, also accepted on input.
    pub fn snake_case_name(self) -> String {
        self.name().replace('-', "_")
    }

    /// Default length of a run, s: one full manoeuvre (a lap, both lobes,
    /// three sine periods, three stop-and-go cycles).
    pub fn default_duration(self) -> f64 {
        match self {
            Scenario::Straight => 60.0,
            Scenario::Circle => 2.0 * PI * CIRCLE_RADIUS / CRUISE_SPEED,
            Scenario::FigureEight => 4.0 * PI * EIGHT_RADIUS / CRUISE_SPEED,
            Scenario::Sinusoid => 3.0 * SINE_PERIOD,
            Scenario::StopAndGo => 3.0 * STOP_AND_GO_PHASES.iter().sum::<f64>(),
        }
    }

    /// The leader's commanded twist at time `t` (s).
    pub fn leader_twist(self, t: f64) -> Twist {
        let v = CRUISE_SPEED;
        match self {
            Scenario::Straight => Twist { v, omega: 0.0 },
            Scenario::Circle => Twist {
                v,
                omega: v / CIRCLE_RADIUS,
            },
            Scenario::FigureEight => {
                let lobe = 2.0 * PI * EIGHT_RADIUS / v;
                let sign = if (t / lobe).floor() as i64 % 2 == 0 {
                    1.0
                } else {
                    -1.0
                };
                Twist {
                    v,
                    omega: sign * v / EIGHT_RADIUS,
                }
            }
            Scenario::Sinusoid => {
                // θ(t) = A sin(2πt/T)  ⇒  ω = A (2π/T) cos(2πt/T).
                let w = 2.0 * PI / SINE_PERIOD;
                Twist {
                    v,
                    omega: SINE_HEADING_AMPLITUDE * w * (w * t).cos(),
                }
            }
            Scenario::StopAndGo => Twist {
                v: stop_and_go_speed(t),
                omega: 0.0,
            },
        }
    }
}

/// The stop-and-go speed profile: cruise, linear ramp down, stand, linear
/// ramp up, repeated (phase lengths [`STOP_AND_GO_PHASES`]).
fn stop_and_go_speed(t: f64) -> f64 {
    let [cruise, brake, stand, accelerate] = STOP_AND_GO_PHASES;
    let cycle = cruise + brake + stand + accelerate;
    let tau = t.rem_euclid(cycle);
    if tau < cruise {
        CRUISE_SPEED
    } else if tau < cruise + brake {
        CRUISE_SPEED * (1.0 - (tau - cruise) / brake)
    } else if tau < cruise + brake + stand {
        0.0
    } else {
        CRUISE_SPEED * (tau - cruise - brake - stand) / accelerate
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scenario {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Scenario::ALL
            .into_iter()
            .find(|sc| sc.name() == s || sc.snake_case_name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Scenario::ALL.iter().map(|s| s.name()).collect();
                format!(
                    "unknown scenario '{s}' (expected one of: {})",
                    names.join(", ")
                )
            })
    }
}
