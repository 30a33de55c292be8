//! The camera model and the Kalman filter against independent theory: the
//! scalar Riccati steady state, the χ² consistency of the filter's
//! covariance, a finite-difference Jacobian, and the latency compensation
//! against a filter that had the frame at once.

use formation::estimate::{
    Camera, Ekf, EstimatorKind, Measurement, MeasurementModel, PoseEstimator, ProcessNoise,
    OUTLIER_GATE,
};
use formation::robot::{integrate, wrap_angle};
use formation::{Pose, Twist};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Steps before statistics are taken: the filter's covariance converges
/// geometrically, at a rate of about K ≈ 0.1 per step here, so 500 steps
/// leave nothing of the start.
const BURN_IN: usize = 500;
/// Samples of the estimate error after the burn-in.
const SAMPLES: usize = 100_000;
/// Relative agreement of the converged covariance with the Riccati value:
/// both are the same fixed point, reached to rounding after the burn-in.
const RICCATI_TOL: f64 = 1e-9;
/// Largest cross-covariance between position and heading at standstill,
/// where F = I keeps the axes apart: rounding of zero.
const UNCOUPLED: f64 = 1e-15;
/// Agreement of two computations of the same filter in another order of
/// operations: rounding of values of order 1.
const ROUNDING: f64 = 1e-12;

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The scalar random walk's steady-state posterior variance: the prior
/// P⁻ solves P⁻ = P⁻ r / (P⁻ + r) + q, i.e. P⁻² − q P⁻ − q r = 0, so
/// P⁻ = (q + √(q² + 4 q r)) / 2, and the posterior is P⁻ r / (P⁻ + r).
fn riccati_posterior(q: f64, r: f64) -> f64 {
    let prior = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
    prior * r / (prior + r)
}

#[test]
fn standing_robot_filter_reaches_the_riccati_steady_state() {
    // At standstill F = I: three independent scalar random walks.
    let model = MeasurementModel {
        position: 0.01,
        heading: 0.02,
        ..Default::default()
    };
    let process = ProcessNoise {
        position: 1e-3,
        heading: 2e-3,
    };
    let (r, q) = (model.covariance(), process.covariance());
    let mut ekf = Ekf::new(Pose::default(), r);
    let still = Twist::default();
    for _ in 0..BURN_IN {
        ekf.predict(still, 0.1, &q);
        assert!(ekf.correct(Pose::default(), &r, OUTLIER_GATE));
    }
    for (i, (qi, ri)) in [(1e-6, 1e-4), (1e-6, 1e-4), (4e-6, 4e-4)]
        .into_iter()
        .enumerate()
    {
        let expected = riccati_posterior(qi, ri);
        let got = ekf.covariance[(i, i)];
        assert!(
            (got - expected).abs() <= RICCATI_TOL * expected,
            "axis {i}: P = {got:e}, Riccati {expected:e}"
        );
    }
    // No correlation between the axes at standstill.
    assert!(ekf.covariance[(0, 2)].abs() < UNCOUPLED && ekf.covariance[(1, 2)].abs() < UNCOUPLED);
}

#[test]
fn estimate_error_variance_matches_the_riccati_value_on_a_random_walk() {
    // A plant that really is a random walk of variance q per step, measured
    // with noise r: the estimate error variance is the Riccati posterior.
    let (qs, rs) = (1e-3, 0.01);
    let (q, r) = (qs * qs, rs * rs);
    let model = MeasurementModel {
        position: rs,
        heading: rs,
        ..Default::default()
    };
    let process = ProcessNoise {
        position: qs,
        heading: qs,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut truth = Pose::default();
    let mut ekf = Ekf::new(truth, model.covariance());
    let (qm, rm) = (process.covariance(), model.covariance());
    let mut sq = [0.0; 3];
    for k in 0..BURN_IN + SAMPLES {
        truth.x += qs * normal(&mut rng);
        truth.y += qs * normal(&mut rng);
        truth.theta += qs * normal(&mut rng);
        ekf.predict(Twist::default(), 0.1, &qm);
        let z = Pose::new(
            truth.x + rs * normal(&mut rng),
            truth.y + rs * normal(&mut rng),
            truth.theta + rs * normal(&mut rng),
        );
        ekf.correct(z, &rm, f64::INFINITY);
        if k >= BURN_IN {
            let e = ekf.pose();
            sq[0] += (e.x - truth.x).powi(2);
            sq[1] += (e.y - truth.y).powi(2);
            sq[2] += wrap_angle(e.theta - truth.theta).powi(2);
        }
    }
    let expected = riccati_posterior(q, r);
    // The error is correlated over about 1/K ≈ 10 steps, so 10⁵ samples
    // hold about 10⁴ independent ones: the sample variance's relative
    // standard deviation is √(2/10⁴) ≈ 1.4 %; 7 % is five of those.
    const TOL: f64 = 0.07;
    for (axis, s) in sq.iter().enumerate() {
        let var = s / SAMPLES as f64;
        assert!(
            (var / expected - 1.0).abs() < TOL,
            "axis {axis}: variance {var:e}, Riccati {expected:e}"
        );
    }
}

#[test]
fn moving_filter_is_consistent_nees_near_three() {
    // Driving a circle with process noise on the pose: the normalised
    // estimation error squared eᵀ P⁻¹ e of a consistent filter has the χ²
    // mean of 3 (its dimension), independently of how the axes couple.
    let model = MeasurementModel {
        position: 0.01,
        heading: 0.02,
        ..Default::default()
    };
    let process = ProcessNoise {
        position: 5e-4,
        heading: 1e-3,
    };
    let (qm, rm) = (process.covariance(), model.covariance());
    let twist = Twist {
        v: 0.3,
        omega: 0.075,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut truth = Pose::default();
    let mut ekf = Ekf::new(truth, rm);
    let mut nees = 0.0;
    for k in 0..BURN_IN + SAMPLES {
        truth = integrate(truth, twist, 0.1);
        truth.x += process.position * normal(&mut rng);
        truth.y += process.position * normal(&mut rng);
        truth.theta += process.heading * normal(&mut rng);
        ekf.predict(twist, 0.1, &qm);
        let z = Pose::new(
            truth.x + model.position * normal(&mut rng),
            truth.y + model.position * normal(&mut rng),
            truth.theta + model.heading * normal(&mut rng),
        );
        ekf.correct(z, &rm, f64::INFINITY);
        if k >= BURN_IN {
            let p = ekf.pose();
            let e = Vector3::new(
                p.x - truth.x,
                p.y - truth.y,
                wrap_angle(p.theta - truth.theta),
            );
            nees += (e.transpose() * ekf.covariance.try_inverse().unwrap() * e)[0];
        }
    }
    let mean = nees / SAMPLES as f64;
    // χ²₃ has variance 6; with ~10⁴ independent samples (correlation over
    // ~10 steps) the mean's standard deviation is √(6/10⁴) ≈ 0.025; 0.15 is
    // six of those, and a filter that is off by 10 % in its covariance
    // would miss by 0.3.
    const TOL: f64 = 0.15;
    assert!((mean - 3.0).abs() < TOL, "mean NEES {mean}");
}

#[test]
fn prediction_jacobian_matches_a_finite_difference() {
    // F of Ekf::predict against central differences of the exact arc.
    let twist = Twist { v: 0.3, omega: 0.9 };
    let p0 = Pose::new(0.4, -0.2, 0.7);
    let q = Matrix3::zeros();
    // P = I makes F Fᵀ the predicted covariance.
    let mut ekf = Ekf {
        state: Vector3::new(p0.x, p0.y, p0.theta),
        covariance: Matrix3::identity(),
    };
    ekf.predict(twist, 0.1, &q);
    // Step of the central difference: the arc is smooth, the truncation
    // error is O(h²) ≈ 1e-12, rounding ≈ 1e-16/h ≈ 1e-10.
    const H: f64 = 1e-6;
    // F Fᵀ from the difference quotients: a hundred times their error.
    const JACOBIAN_TOL: f64 = 1e-8;
    let mut f = Matrix3::zeros();
    for c in 0..3 {
        let mut a = [p0.x, p0.y, p0.theta];
        let mut b = a;
        a[c] += H;
        b[c] -= H;
        let pa = integrate(Pose::new(a[0], a[1], a[2]), twist, 0.1);
        let pb = integrate(Pose::new(b[0], b[1], b[2]), twist, 0.1);
        f[(0, c)] = (pa.x - pb.x) / (2.0 * H);
        f[(1, c)] = (pa.y - pb.y) / (2.0 * H);
        f[(2, c)] = (pa.theta - pb.theta) / (2.0 * H);
    }
    let expected = f * f.transpose();
    assert!(
        (ekf.covariance - expected).abs().max() < JACOBIAN_TOL,
        "{} vs {}",
        ekf.covariance,
        expected
    );
}

#[test]
fn a_late_frame_gives_what_the_frame_at_once_would_have_predicted() {
    // Estimator A gets frame i at step i; B (latency m) at step i + m. At
    // step k, B must equal A's filter at k − m predicted over the m twists
    // applied since.
    const LATENCY: usize = 3;
    let dt = 0.1;
    let model = MeasurementModel {
        position: 0.01,
        heading: 0.02,
        latency: LATENCY as f64 * dt,
        ..Default::default()
    };
    let instant = MeasurementModel {
        latency: 0.0,
        ..model
    };
    let process = ProcessNoise::DEFAULT;
    let mut a = PoseEstimator::new(EstimatorKind::Kalman, &instant, process, dt);
    let mut b = PoseEstimator::new(EstimatorKind::Kalman, &model, process, dt);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut truth = Pose::default();
    let mut frames = Vec::new();
    let mut twists = Vec::new();
    let mut a_filters: Vec<Ekf> = Vec::new();
    let mut applied = Twist::default();
    for k in 0..60u64 {
        let z = Pose::new(
            truth.x + 0.01 * normal(&mut rng),
            truth.y + 0.01 * normal(&mut rng),
            truth.theta + 0.02 * normal(&mut rng),
        );
        frames.push(z);
        let _ = a.step(k, applied, Some(Measurement { pose: z, taken: k }));
        a_filters.push(*a.filter().unwrap());
        let late = if k == 0 {
            Some(Measurement { pose: z, taken: 0 })
        } else {
            (k as usize > LATENCY).then(|| Measurement {
                pose: frames[k as usize - LATENCY],
                taken: k - LATENCY as u64,
            })
        };
        let got = b.step(k, applied, late).unwrap();
        if k as usize > 2 * LATENCY {
            let mut reference = a_filters[k as usize - LATENCY];
            for t in &twists[k as usize - LATENCY..] {
                reference.predict(*t, dt, &process.covariance());
            }
            let r = reference.pose();
            let err = (got.x - r.x).abs() + (got.y - r.y).abs() + (got.theta - r.theta).abs();
            assert!(err < ROUNDING, "step {k}: {got:?} vs {r:?}");
        }
        applied = Twist {
            v: 0.3,
            omega: 0.5 * (0.2 * k as f64).sin(),
        };
        twists.push(applied);
        truth = integrate(truth, applied, dt);
    }
    assert_eq!(a.stats().rejected + b.stats().rejected, 0);
}

#[test]
fn outliers_are_rejected_and_leave_the_estimate_alone() {
    let model = MeasurementModel {
        position: 0.01,
        heading: 0.02,
        ..Default::default()
    };
    let mut e = PoseEstimator::new(EstimatorKind::Kalman, &model, ProcessNoise::DEFAULT, 0.1);
    let still = Twist::default();
    for k in 0..50 {
        e.step(
            k,
            still,
            Some(Measurement {
                pose: Pose::default(),
                taken: k,
            }),
        );
    }
    let before = e.step(50, still, None).unwrap();
    // 30 cm off: 30 σ of the camera, far outside the χ² gate.
    let after = e
        .step(
            51,
            still,
            Some(Measurement {
                pose: Pose::new(0.3, 0.0, 0.0),
                taken: 51,
            }),
        )
        .unwrap();
    assert_eq!(before, after);
    assert_eq!(e.stats().rejected, 1);
    // The raw kind passes it on as it is.
    let mut raw = PoseEstimator::new(EstimatorKind::Raw, &model, ProcessNoise::DEFAULT, 0.1);
    let z = Pose::new(0.3, 0.0, 0.0);
    assert_eq!(
        raw.step(0, still, Some(Measurement { pose: z, taken: 0 })),
        Some(z)
    );
    assert_eq!(raw.step(1, still, None), Some(z));
}

#[test]
fn camera_delivers_at_its_rate_and_latency_with_its_noise() {
    let dt = 0.1;
    let model = MeasurementModel {
        position: 0.01,
        heading: 0.02,
        frame_period: 0.2,
        latency: 0.3,
        ..Default::default()
    };
    let mut cam = Camera::new(model, dt);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let truth = [Pose::new(1.0, 2.0, 0.5)];
    let mut arrivals = Vec::new();
    let (mut sx, mut st, mut n) = (0.0, 0.0, 0usize);
    for k in 0..20_000u64 {
        if let Some(f) = cam.step(k, &truth, &mut rng) {
            arrivals.push((k, f[0].taken));
            sx += (f[0].pose.x - 1.0).powi(2);
            st += (f[0].pose.theta - 0.5).powi(2);
            n += 1;
        }
    }
    // Step 0 at once, then frames taken every 2 steps arriving 3 steps later.
    assert_eq!(&arrivals[..4], &[(0, 0), (5, 2), (7, 4), (9, 6)]);
    // Sample σ of 10⁴ Gaussian values: relative error ~ 1/√(2·10⁴) ≈ 0.7 %;
    // 4 % is more than five of those.
    const TOL: f64 = 0.04;
    let (sigma_x, sigma_t) = ((sx / n as f64).sqrt(), (st / n as f64).sqrt());
    assert!((sigma_x / 0.01 - 1.0).abs() < TOL, "σ_x {sigma_x}");
    assert!((sigma_t / 0.02 - 1.0).abs() < TOL, "σ_θ {sigma_t}");
}

#[test]
fn camera_outliers_come_at_their_rate() {
    let model = MeasurementModel {
        outlier_probability: 0.1,
        outlier_size: 0.5,
        ..Default::default()
    };
    let mut cam = Camera::new(model, 0.1);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let truth = [Pose::default()];
    let n = 20_000;
    let off = (0..n)
        .filter(|&k| cam.step(k, &truth, &mut rng).unwrap()[0].pose != Pose::default())
        .count();
    // Binomial(2·10⁴, 0.1): σ = √(n p (1 − p)) ≈ 42, i.e. 0.2 % of n; 1 % is
    // five of those.
    const TOL: f64 = 0.01;
    assert!((off as f64 / n as f64 - 0.1).abs() < TOL, "{off} outliers");
}

#[test]
fn wheel_slip_spreads_the_driven_twist_as_the_wheel_geometry_says() {
    // Driving straight at v, each wheel at v/r with relative error σ:
    // v = r(Ω_l + Ω_r)/2 has σ_v = v σ/√2, ω = r(Ω_r − Ω_l)/(2b) has
    // σ_ω = √2 v σ/(2b), and both have mean of the command.
    let robot = formation::RobotParams::default();
    let twist = Twist { v: 0.3, omega: 0.0 };
    let slip = 0.01;
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    assert_eq!(formation::sim::slipped(&robot, twist, 0.0, &mut rng), twist);
    let n = SAMPLES;
    let (mut sv, mut sw, mut mv) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        let d = formation::sim::slipped(&robot, twist, slip, &mut rng);
        mv += d.v;
        sv += (d.v - twist.v).powi(2);
        sw += d.omega.powi(2);
    }
    let (mv, sv, sw) = (
        mv / n as f64,
        (sv / n as f64).sqrt(),
        (sw / n as f64).sqrt(),
    );
    let sigma_v = twist.v * slip / 2f64.sqrt();
    let sigma_w = 2f64.sqrt() * twist.v * slip / (2.0 * robot.half_axle);
    // 10⁵ independent samples: σ's relative error ≈ 1/√(2·10⁵) ≈ 0.2 %,
    // the mean's ≈ σ_v/√10⁵ ≈ 7e-6 m/s; 2 % and 5e-5 m/s are far beyond.
    const SIGMA_TOL: f64 = 0.02;
    const MEAN_TOL: f64 = 5e-5;
    assert!((mv - twist.v).abs() < MEAN_TOL, "mean v {mv}");
    assert!(
        (sv / sigma_v - 1.0).abs() < SIGMA_TOL,
        "σ_v {sv} vs {sigma_v}"
    );
    assert!(
        (sw / sigma_w - 1.0).abs() < SIGMA_TOL,
        "σ_ω {sw} vs {sigma_w}"
    );
}
