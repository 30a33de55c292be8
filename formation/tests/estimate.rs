//! The pose filter against its theory: with an exact motion model, white
//! measurement noise of variance σ² leaves α/(2 − α)·σ² in the estimate.

use formation::estimate::PoseFilter;
use formation::robot::integrate;
use formation::{Pose, Twist};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Samples of the estimate error (after the burn-in).
const SAMPLES: usize = 200_000;
/// Steps before the variance is measured (the start transient decays as (1 − α)^k).
const BURN_IN: usize = 200;
/// Relative tolerance on the variance: the estimate errors are correlated
/// over ~1/α steps, so the sample variance of 2·10⁵ of them has a relative
/// standard deviation of about √(2/(α N)) ≈ 0.6 % at α = 0.3; 4 % is
/// more than six of those.
const VARIANCE_TOL: f64 = 0.04;

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[test]
fn estimate_variance_matches_alpha_over_two_minus_alpha() {
    let sigma = 0.01;
    for alpha in [0.15, 0.3, 1.0] {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut filter = PoseFilter::new(alpha).unwrap();
        // A robot on a circle: the prediction is exact.
        let twist = Twist { v: 0.3, omega: 0.2 };
        let mut truth = Pose::new(0.0, 0.0, 0.0);
        let (mut sum_sq_x, mut sum_sq_t) = (0.0, 0.0);
        for k in 0..BURN_IN + SAMPLES {
            truth = integrate(truth, twist, 0.1);
            let z = Pose::new(
                truth.x + sigma * normal(&mut rng),
                truth.y + sigma * normal(&mut rng),
                truth.theta + sigma * normal(&mut rng),
            );
            let e = filter.update(z, twist, 0.1);
            if k >= BURN_IN {
                sum_sq_x += (e.x - truth.x).powi(2);
                sum_sq_t += (e.theta - truth.theta).powi(2);
            }
        }
        let want = alpha / (2.0 - alpha) * sigma * sigma;
        for (name, got) in [
            ("x", sum_sq_x / SAMPLES as f64),
            ("θ", sum_sq_t / SAMPLES as f64),
        ] {
            assert!(
                (got / want - 1.0).abs() < VARIANCE_TOL,
                "α = {alpha}, {name}: variance {got:.3e}, theory {want:.3e}"
            );
        }
    }
    assert!(PoseFilter::new(0.0).is_none() && PoseFilter::new(1.5).is_none());
}
