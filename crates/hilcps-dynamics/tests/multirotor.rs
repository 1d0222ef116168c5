//! The multi-rotor's matrices and behaviour, and the linear system's stepping.

use hilcps_dynamics::multirotor::{OMEGA, THETA, VY};
use hilcps_dynamics::{DynamicsError, LinearSystem, Multirotor};

fn paper() -> LinearSystem {
    Multirotor::paper().linear_system(0.04).unwrap()
}

#[test]
fn every_entry_of_a_and_b_for_table_1() {
    let s = paper();
    // Table 1.
    let (dt, g, m, ix, k1, k2, k3) = (0.04, 9.8, 0.25, 0.01, -0.1, -1.0, -30.0);
    #[rustfmt::skip]
    let a = [
        1.0, 0.0, 0.0,             dt,  0.0,              0.0,
        0.0, 1.0, 0.0,             0.0, dt,               0.0,
        0.0, 0.0, 1.0,             0.0, 0.0,              dt,
        0.0, 0.0, g * dt,          1.0, 0.0,              0.0,
        0.0, 0.0, 0.0,             0.0, 1.0 + k1 * dt,    0.0,
        0.0, 0.0, k2 * dt,         0.0, 0.0,              1.0 + k3 * dt,
    ];
    #[rustfmt::skip]
    let b = [
        0.0,       0.0,
        0.0,       0.0,
        0.0,       0.0,
        0.0,       0.0,
        0.0,       dt / m,
        dt / ix,   0.0,
    ];
    assert_eq!(s.a(), &a);
    assert_eq!(s.b(), &b);
    // The same numbers as literals, to the last digit that matters.
    let close = |x: f64, y: f64| (x - y).abs() < 1e-15;
    assert!(close(s.a()[3 * 6 + 2], 0.392));
    assert!(close(s.a()[4 * 6 + 4], 0.996));
    assert!(close(s.a()[5 * 6 + 2], -0.04));
    assert!(close(s.a()[5 * 6 + 5], -0.2));
    assert!(close(s.b()[4 * 2 + 1], 0.16));
    assert!(close(s.b()[5 * 2], 4.0));
    assert_eq!((s.state_dim(), s.input_dim()), (6, 2));
}

#[test]
fn one_step_against_hand_arithmetic() {
    let s = paper();
    let x = [1.0, 2.0, 0.1, 0.5, -2.0, 0.3];
    let u = [0.01, -0.05];
    let y = s.step(&x, &u);
    // px + vx dt, py + vy dt, theta + omega dt, vx + g theta dt,
    // vy (1 + k1 dt) + T dt / m, omega (1 + k3 dt) + k2 theta dt + alpha dt / Ix.
    let expected = [1.02, 1.92, 0.112, 0.5392, -1.992 - 0.008, -0.06 - 0.004 + 0.04];
    for (i, (a, b)) in y.iter().zip(expected).enumerate() {
        assert!((a - b).abs() < 1e-14, "state {i}: {a} vs {b}");
    }
}

#[test]
fn omega_alternates_sign_and_attitude_settles_at_100_alpha() {
    let s = paper();
    // Free response of omega alone: the fast eigenvalue ~ -0.2 flips its sign every step.
    let mut x = vec![0.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let mut signs = Vec::new();
    for _ in 0..6 {
        x = s.step(&x, &[0.0, 0.0]);
        signs.push(x[OMEGA].signum());
    }
    assert_eq!(&signs[..4], &[-1.0, 1.0, -1.0, 1.0]);
    // Steady attitude theta = -alpha / (k2 Ix) = 100 alpha (the slow mode takes ~30 s).
    let alpha = 1e-3;
    let mut x = vec![0.0; 6];
    for _ in 0..25_000 {
        x = s.step(&x, &[alpha, 0.0]);
    }
    assert!((x[THETA] - 100.0 * alpha).abs() < 1e-6, "theta = {}", x[THETA]);
    assert_eq!(Multirotor::paper().steady_attitude(alpha), 100.0 * alpha);
    // The hold thrust keeps the descent speed constant (no gravity on vy).
    let mr = Multirotor::paper();
    let t = mr.hold_thrust(-2.0);
    assert!((t + 0.05).abs() < 1e-15);
    let x = s.step(&[0.0, 10.0, 0.0, 0.0, -2.0, 0.0], &[0.0, t]);
    assert!((x[VY] + 2.0).abs() < 1e-15);
}

#[test]
fn lateral_gains_place_the_poles() {
    // Characteristic polynomial s^4 - k3 s^3 + (ka/Ix - k2) s^2 + g kd/Ix s + g kp/Ix
    // must equal (s + p)^3 (s + a), a = -k3 - 3p.
    let m = Multirotor::paper();
    let p = 1.3;
    let (kp, kd, ka) = m.lateral_gains(p);
    let a = -m.k3 - 3.0 * p;
    let c2 = ka / m.inertia - m.k2;
    let c1 = m.g * kd / m.inertia;
    let c0 = m.g * kp / m.inertia;
    assert!((c2 - (3.0 * p * a + 3.0 * p * p)).abs() < 1e-9);
    assert!((c1 - (3.0 * p * p * a + p * p * p)).abs() < 1e-9);
    assert!((c0 - p * p * p * a).abs() < 1e-9);
}

#[test]
fn batch_simulation_equals_one_by_one() {
    let s = paper();
    let count = 7;
    let steps = 30;
    let x0s: Vec<f64> = (0..count * 6).map(|i| (i as f64 * 0.37).sin()).collect();
    let inputs: Vec<f64> = (0..steps * count * 2).map(|i| 0.01 * (i as f64 * 0.11).cos()).collect();
    let batch = s.simulate_batch(&x0s, &inputs, steps).unwrap();
    assert_eq!(batch.len(), (steps + 1) * count * 6);
    for i in 0..count {
        let own: Vec<f64> =
            (0..steps).flat_map(|k| inputs[(k * count + i) * 2..(k * count + i) * 2 + 2].to_vec()).collect();
        let traj = s.simulate(&x0s[i * 6..(i + 1) * 6], &own).unwrap();
        for k in 0..=steps {
            let b = &batch[(k * count + i) * 6..(k * count + i + 1) * 6];
            assert_eq!(b, &traj[k * 6..(k + 1) * 6], "state {i}, step {k}");
        }
    }
    // step_batch is the same as step.
    let mut states = x0s.clone();
    s.step_batch(&mut states, &inputs[..count * 2]).unwrap();
    assert_eq!(&states[..6], s.step(&x0s[..6], &inputs[..2]).as_slice());
    assert!(matches!(s.step_batch(&mut states, &inputs[..3]), Err(DynamicsError::Shape { .. })));
}

#[test]
fn linear_system_validates_shapes_and_values() {
    let e = LinearSystem::new(2, 1, vec![1.0; 3], vec![0.0; 2]).unwrap_err();
    assert!(matches!(&e, DynamicsError::Shape { field, .. } if field == "A"), "{e}");
    let e = LinearSystem::new(2, 1, vec![1.0; 4], vec![0.0; 3]).unwrap_err();
    assert!(matches!(&e, DynamicsError::Shape { field, .. } if field == "B"), "{e}");
    let e = LinearSystem::new(2, 1, vec![1.0, f64::NAN, 0.0, 1.0], vec![0.0; 2]).unwrap_err();
    assert_eq!(e.to_string(), "field `A`: non-finite value at row 0, column 1");
    let e = LinearSystem::from_rows(&[vec![1.0, 0.0], vec![0.0]], &[vec![1.0], vec![1.0]]).unwrap_err();
    assert!(e.to_string().contains("row 1 with 1 entries"), "{e}");
    let e = LinearSystem::from_rows(&[vec![1.0]], &[vec![1.0], vec![2.0]]).unwrap_err();
    assert!(e.to_string().contains("1 rows"), "{e}");
    let e = Multirotor { mass: 0.0, ..Multirotor::paper() }.linear_system(0.04).unwrap_err();
    assert!(e.to_string().contains("mass"), "{e}");
    let e = Multirotor::paper().linear_system(-1.0).unwrap_err();
    assert!(e.to_string().contains("dt"), "{e}");
    let s = LinearSystem::from_rows(&[vec![1.0, 1.0], vec![0.0, 1.0]], &[vec![0.0], vec![1.0]]).unwrap();
    assert_eq!(s.simulate(&[0.0, 0.0], &[1.0, 1.0]).unwrap(), vec![0.0, 0.0, 0.0, 1.0, 1.0, 2.0]);
    assert!(s.simulate(&[0.0], &[1.0]).is_err());
}

#[test]
fn attitude_block_eigenvalues_are_as_documented() {
    // [[1, dt], [k2 dt, 1 + k3 dt]]: trace 0.8, det -0.1984.
    let a = paper();
    let (p, q, r, s) = (a.a()[2 * 6 + 2], a.a()[2 * 6 + 5], a.a()[5 * 6 + 2], a.a()[5 * 6 + 5]);
    let (tr, det) = (p + s, p * s - q * r);
    let disc = (tr * tr / 4.0 - det).sqrt();
    let (fast, slow) = (tr / 2.0 - disc, tr / 2.0 + disc);
    assert!((fast + 0.19867).abs() < 1e-5, "{fast}");
    assert!((slow - 0.99867).abs() < 1e-5, "{slow}");
    // The slow mode's time constant is about 30 s.
    assert!((0.04 / (1.0 - slow) - 30.0).abs() < 0.1);
}

#[test]
fn input_bounds_and_boxes() {
    use hilcps_dynamics::{BoxRegion, InputBounds};
    let b = InputBounds::paper();
    assert!(b.contains(&[0.5, -1.7]) && !b.contains(&[0.51, 0.0]) && !b.contains(&[0.0]));
    let mut u = [2.0, f64::NAN];
    b.clamp(&mut u);
    assert_eq!(u, [0.5, -1.7]);
    assert!(InputBounds::new(vec![1.0], vec![0.0]).unwrap_err().to_string().contains("above"));
    let r = BoxRegion::xy([-1.0, 1.0], [3.0, 4.5]).unwrap();
    assert!(r.contains(&[0.0, 3.0, 9.0, 9.0, 9.0, 9.0]) && !r.contains(&[1.1, 3.5, 0.0, 0.0, 0.0, 0.0]));
    assert!(BoxRegion::new(vec![0, 0], vec![0.0, 0.0], vec![1.0, 1.0]).is_err());
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let mut v = [0.0; 2];
    for _ in 0..100 {
        b.sample_uniform_into(&mut rng, &mut v);
        assert!(b.contains(&v));
    }
}
