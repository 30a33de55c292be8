//! Neighbour-referenced platoon of differential-drive robots, after
//! "Decentralized Formation Control of Autonomous Mobile Robots" (the paper in
//! `shared/reference/`).
//!
//! * [`robot`]: kinematics (eq. 1-7), wheel limits, exact unicycle steps.
//! * [`tracking`]: the target-tracking error (eq. 8-11).
//! * [`platoon`]: the neighbour-referenced errors (eq. 18-27) and the
//!   feedforward from neighbours, with the 2-D reading documented there.
//! * [`path`]: the recorded path of the robot in front.
//! * [`controller`]: local controllers (DLQR eq. 28-29, explicit MPC eq.
//!   30-31, both generated) through the `runtime` crate; [`laws`]: the two
//!   generated modules as `runtime::ControlLaw`s.
//! * [`scenario`]: the leader's paths.
//! * [`estimate`]: the camera-like pose measurement and the Kalman filter
//!   that estimates each robot's pose from it and the applied inputs.
//! * [`sim`]: the simulated closed loop.
//! * [`paper`]: the paper's Tables 1-9, the experiment's conditions as
//!   read here, and the comparison with ours.
//! * [`net`]: networked agents over UDP (`formation run`) and each robot
//!   its own process (`formation agent`, `formation launch`).
//! * [`log`], [`metrics`], [`report`], [`plots`]: the record of a run, its
//!   metrics in the paper's table form, and the files written from them
//!   (shared by simulated and networked runs).

pub mod cli;
pub mod controller;
pub mod error;
pub mod estimate;
pub mod laws;
pub mod log;
pub mod metrics;
pub mod net;
pub mod paper;
pub mod path;
pub mod platoon;
pub mod plots;
pub mod report;
pub mod robot;
pub mod scenario;
pub mod sim;
pub mod tracking;

pub use controller::{
    CommandSource, ControlOutput, GeneratedController, LinearFeedback, LocalController,
    LocalControllerKind,
};
pub use error::FormationError;
pub use estimate::{EstimatorKind, MeasurementModel, PoseEstimator, ProcessNoise};
pub use log::{MessageStats, RobotSample, RunLog, RunMeta};
pub use metrics::{ErrorStats, Metrics, PursuerMetrics, StringStability};
pub use platoon::{
    neighbour_errors, NeighbourErrors, NeighbourState, PathHistory, PathPoint, PlatoonParams,
    Referencing, SpeedFeedforward,
};
pub use report::{format_csv, format_tables, metrics_json, write_outputs, WrittenOutputs};
pub use robot::{integrate, Pose, RobotParams, Twist, WheelSpeeds};
pub use scenario::Scenario;
pub use sim::{simulate, simulate_with, PlacementError, PlatoonObserver, SimConfig};
pub use tracking::{tracking_error, ErrorState};
