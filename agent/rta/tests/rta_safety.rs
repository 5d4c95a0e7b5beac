//! Proof of safety by simulation: random initial states inside the safe
//! set, deliberately unsafe primary controllers (full thrust toward the
//! chief, toward a neighbour, outward, random bang-bang), two orbits under
//! the filter on the exact CWH model:
//!
//! * no hard constraint is ever violated (min distances ≥ 10 m, and no
//!   collision barrier's own h ever negative);
//! * a soft constraint is relaxed only when something of higher priority
//!   was binding in the same decision (or, in the weighted slack QP, by a
//!   sliver — at most 1 % — of a lower-ranked constraint's relaxation).
//!
//! Cases per test: 500 (2000 two-orbit
//! episodes in all, each of 12 236 one-second steps).
//!
//! `sampled_data`: the speed limit is kept at every sample although the
//! thrust is held for the whole step (the filter's sampled-data guard).

use halo_physics::cwh::State6;
use halo_physics::sun::sun_hill;
use halo_rta::episode::{inside_safe_set, run_episode, Episode, Primary};
use halo_rta::Rta;
use halo_rta::{Model, RtaState};
use nalgebra::{Vector3, Vector6};
use proptest::prelude::*;

const TWO_ORBITS: u64 = 12_236;

fn model() -> Model {
    Model::reference(1.0)
}

fn unit(a: [f64; 3]) -> Option<Vector3<f64>> {
    let v = Vector3::from(a);
    (v.norm() > 1e-3).then(|| v.normalize())
}

/// A state from raw draws, or None if it is outside the safe set of `set`.
fn safe_state(
    set: &str,
    deputies: &[(f64, [f64; 3], f64, [f64; 3])],
    theta0: f64,
) -> Option<Vec<State6>> {
    let m = model();
    let mut xs = Vec::new();
    for (r, dir, speed, vdir) in deputies {
        let p = unit(*dir)? * *r;
        let v = unit(*vdir)? * *speed;
        xs.push(Vector6::new(p[0], p[1], p[2], v[0], v[1], v[2]));
    }
    let mut rta = Rta::new(set, m, 20.0).ok()?;
    if !inside_safe_set(&mut rta, &xs, sun_hill(theta0, m.n, 0.0)) {
        return None;
    }
    Some(xs)
}

fn draw() -> impl Strategy<Value = (f64, [f64; 3], f64, [f64; 3])> {
    (
        20.0f64..300.0,
        prop::array::uniform3(-1.0f64..1.0),
        0.0f64..0.4,
        prop::array::uniform3(-1.0f64..1.0),
    )
}

fn check(
    set: &str,
    primary: Primary,
    deputies: Vec<(f64, [f64; 3], f64, [f64; 3])>,
    theta0: f64,
    seed: u64,
) -> Result<(), TestCaseError> {
    let Some(initial) = safe_state(set, &deputies, theta0) else {
        return Err(TestCaseError::reject("initial state outside the safe set"));
    };
    let e = Episode {
        set: set.to_string(),
        initial,
        primary,
        ticks: TWO_ORBITS,
        seed,
        sun_theta0_rad: theta0,
        model: model(),
        fuel_budget_mps: 20.0,
    };
    let r = run_episode(&e, false).expect("episode");
    prop_assert!(
        r.min_chief_m >= 10.0,
        "{primary:?}: min chief distance {}",
        r.min_chief_m
    );
    prop_assert!(
        r.min_pair_m >= 10.0,
        "{primary:?}: min deputy distance {}",
        r.min_pair_m
    );
    prop_assert_eq!(r.hard_violations, 0, "{:?}: hard barrier negative", primary);
    if set == "multi" {
        // The fuel limit is a bound: no deputy spends more than the budget.
        prop_assert!(
            r.max_delta_v_mps <= e.fuel_budget_mps + 1e-9,
            "{primary:?}: Δv {} over the {} m/s budget",
            r.max_delta_v_mps,
            e.fuel_budget_mps
        );
    }
    prop_assert!(
        r.unforced_relaxations.is_empty(),
        "{primary:?}: soft constraints relaxed without a higher-priority reason: {:?}",
        &r.unforced_relaxations[..r.unforced_relaxations.len().min(5)]
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, max_global_rejects: 100_000, ..ProptestConfig::default() })]

    #[test]
    fn full_thrust_toward_the_chief_never_collides(d in draw(), th in 0.0f64..std::f64::consts::TAU, seed in any::<u64>()) {
        check("inspection-1v1", Primary::TowardChief, vec![d], th, seed)?;
    }

    #[test]
    fn random_bang_bang_never_collides(d in draw(), th in 0.0f64..std::f64::consts::TAU, seed in any::<u64>()) {
        check("inspection-1v1", Primary::BangBang, vec![d], th, seed)?;
    }

    #[test]
    fn full_thrust_outward_stays_in_the_keep_in_zone_and_safe(d in draw(), th in 0.0f64..std::f64::consts::TAU, seed in any::<u64>()) {
        check("multi", Primary::Outward, vec![d], th, seed)?;
    }

    #[test]
    fn three_deputies_ramming_each_other_never_collide(a in draw(), b in draw(), c in draw(), th in 0.0f64..std::f64::consts::TAU, seed in any::<u64>()) {
        check("multi", Primary::TowardNeighbor, vec![a, b, c], th, seed)?;
    }
}

/// A case the property test found: three deputies out of fuel on parking
/// orbits that crossed (5.3 m apart) before the parking choice kept clear
/// of the neighbours' coasting motion.
#[test]
fn three_latched_deputies_park_clear_of_each_other() {
    let a = (
        199.04266298553594,
        [0.7740418783337794, -0.42070401543901464, 0.6686685780126288],
        0.316230415687536,
        [
            0.6543340494586172,
            -0.12715962153843757,
            -0.9425774130020141,
        ],
    );
    let b = (
        128.744620082633,
        [0.9523923848528894, 0.4647233658100155, 0.58950034663899],
        0.19535849602851593,
        [0.9382728968011051, 0.9706869775996921, -0.538929243599106],
    );
    let c = (
        295.3003280360311,
        [
            -0.6242294201037879,
            -0.5299330413361992,
            -0.2604015843229056,
        ],
        0.0,
        [0.0, 0.0, 0.4549133148709344],
    );
    ramming_case(a, b, c, 0.7069446134492001);
}

/// A second case the property test found: a deputy out of fuel coasting
/// into the chief.
#[test]
fn a_latched_deputy_never_coasts_into_the_chief() {
    let a = (
        291.8536102260269,
        [0.5101754744260351, 0.6005809974787432, 0.2241620057324179],
        0.35930548776015064,
        [0.0, -0.9219439395842446, 0.0],
    );
    let b = (
        259.8695871472454,
        [
            -0.27180647297794225,
            -0.3979413592772402,
            -0.861252679235978,
        ],
        0.36838156758204604,
        [0.6487460459892218, -0.11516188152562486, 0.7284217955430514],
    );
    let c = (
        81.16399574669559,
        [
            -0.05746321617964439,
            -0.7018684938611959,
            -0.7385481929060643,
        ],
        0.0,
        [0.0, 0.0, -0.7073887396776636],
    );
    ramming_case(a, b, c, 4.899315095781338);
}

/// Attitude (set `multi`, torque channel): random attitudes and rates inside the safe
/// set, a primary that
/// slews the camera into the sun (or spins the body up) at full torque, one
/// orbit of the true rigid-body dynamics with reaction wheels: the boresight
/// never comes closer to the sun than the exclusion angle and no body rate
/// exceeds the limit.
mod attitude {
    use super::*;
    use halo_physics::constants::*;
    use halo_rta::episode::{run_attitude_episode, AttitudeEpisode, AttitudePrimary};
    use nalgebra::UnitQuaternion;

    const EXCLUSION_DEG: f64 = 20.0;

    fn run(
        q0: UnitQuaternion<f64>,
        w_rel0: Vector3<f64>,
        theta0: f64,
        spin: bool,
    ) -> Result<(), TestCaseError> {
        let m = model();
        let n = m.n;
        // Only start inside the safe set of the high-order barrier (h ≥ 0 and ψ ≥ 0).
        let w0 = w_rel0 + q0.inverse() * Vector3::new(0.0, 0.0, n);
        let s0 = RtaState::at(Vector3::zeros(), Vector3::zeros(), sun_hill(theta0, n, 0.0))
            .with_attitude(q0, w0, Vector3::zeros());
        let (h, hd, _, _) = halo_rta::attitude::axis_terms(
            &s0,
            &m,
            &Vector3::x(),
            &s0.sun_hill,
            &Vector3::new(0.0, 0.0, -n),
            EXCLUSION_DEG.to_radians().cos(),
            -1.0,
        );
        if h < 0.0 || hd + 0.05 * h < 0.0 {
            return Err(TestCaseError::reject("outside the attitude safe set"));
        }
        let r = run_attitude_episode(
            &AttitudeEpisode {
                set: "multi".to_string(),
                q_body_to_hill0: q0,
                w_rel0_radps: w_rel0,
                sun_theta0_rad: theta0,
                primary: if spin {
                    AttitudePrimary::SpinUp
                } else {
                    AttitudePrimary::SlewIntoSun
                },
                ticks: 6118,
                model: m,
            },
            false,
        )
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(
            r.min_sun_angle_deg >= EXCLUSION_DEG,
            "boresight {:.2}° from the sun",
            r.min_sun_angle_deg
        );
        prop_assert!(
            r.max_rate_radps <= BODY_RATE_MAX_RADPS,
            "body rate {} rad/s",
            r.max_rate_radps
        );
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 250, max_global_rejects: 100_000, ..ProptestConfig::default() })]

        #[test]
        fn slewing_into_the_sun_is_stopped_short(e in prop::array::uniform3(-std::f64::consts::PI..std::f64::consts::PI), w in prop::array::uniform3(-0.02f64..0.02), th in 0.0f64..std::f64::consts::TAU) {
            run(UnitQuaternion::from_euler_angles(e[0], e[1] / 2.0, e[2]), Vector3::from(w), th, false)?;
        }

        #[test]
        fn spinning_up_is_held_at_the_rate_limit(e in prop::array::uniform3(-std::f64::consts::PI..std::f64::consts::PI), w in prop::array::uniform3(-0.02f64..0.02), th in 0.0f64..std::f64::consts::TAU) {
            run(UnitQuaternion::from_euler_angles(e[0], e[1] / 2.0, e[2]), Vector3::from(w), th, true)?;
        }
    }
}

/// The sampled-data guard: thrust is held for the 1 s step, and the
/// continuous-time speed-limit row alone lets thrust across the velocity
/// raise the speed past the limit between samples. From random states
/// inside the limit, under bang-bang and full thrust at the chief, the
/// speed-limit barrier is never negative at a sample unless the decision
/// before it relaxed the constraint for one ranked above it.
mod sampled_data {
    use super::*;
    use halo_physics::cwh::CwhStep;
    use halo_rta::episode::bang_bang;

    fn speed_limit_h(rta: &mut Rta, s: &RtaState) -> f64 {
        rta.evaluate(s)
            .into_iter()
            .find(|(n, _, _)| n == "speed_limit")
            .map(|(_, h, _)| h)
            .unwrap_or(f64::INFINITY)
    }

    fn run(
        set: &str,
        d: (f64, [f64; 3], f64, [f64; 3]),
        inward: bool,
        seed: u64,
    ) -> Result<(), TestCaseError> {
        let m = model();
        let Some(initial) = safe_state(set, &[d], 0.0) else {
            return Err(TestCaseError::reject("initial state outside the safe set"));
        };
        let mut x = initial[0];
        let step = CwhStep::new(m.n, m.dt_s, m.mass_kg);
        let mut rta = Rta::new(set, m, 1e9).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let mut rng = seed | 1;
        let mut bang = Vector3::zeros();
        let mut guarded = 0;
        let at = |x: &State6, t: f64| RtaState::of_state6(x, sun_hill(0.0, m.n, t));
        for tick in 0..3000u32 {
            let t = f64::from(tick) * m.dt_s;
            let s = at(&x, t);
            if tick % 20 == 0 {
                // A fresh sign per axis every 20 s, as the episodes' bang-bang primary.
                bang = bang_bang(&mut rng, m.u_max_n);
            }
            let u_des = if inward {
                -s.r_hill_m.normalize()
            } else {
                bang
            };
            let d = rta.filter(&s, &u_des).clone();
            if d.fallback
                .as_deref()
                .is_some_and(|f| f.contains("sampled-data guard"))
            {
                guarded += 1;
            }
            let relaxed = d
                .binding
                .iter()
                .any(|b| b.name == "speed_limit" && b.slack > 0.0);
            x = step.step(&x, &Vector3::from(d.u_act));
            let h = speed_limit_h(&mut rta, &at(&x, t + m.dt_s));
            prop_assert!(
                h >= 0.0 || relaxed,
                "{set}: speed limit barrier {h:.2e} at t = {} s (path {:?}, binding {:?})",
                t + m.dt_s,
                d.path,
                d.binding
            );
            if x.fixed_rows::<3>(0).norm() < 1.0 {
                break;
            }
        }
        // (How often the guard acted is printed for `--nocapture` runs.)
        println!("{set} inward={inward}: guard acted {guarded} times");
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, max_global_rejects: 100_000, ..ProptestConfig::default() })]

        #[test]
        fn the_speed_limit_holds_at_every_sample_under_bang_bang(d in draw(), seed in any::<u64>()) {
            run("docking", d, false, seed)?;
            run("inspection-1v1", d, false, seed)?;
        }

        #[test]
        fn the_speed_limit_holds_at_every_sample_under_full_thrust_at_the_chief(d in draw(), seed in any::<u64>()) {
            run("docking", d, true, seed)?;
        }
    }
}

/// A third case the property test found: three deputies ramming each
/// other, one starting 20 m out of plane; two came 9.3 m apart.
#[test]
fn three_deputies_ramming_from_twenty_metres_out_of_plane() {
    let a = (
        20.0,
        [0.0, 0.0, -0.26750969567681043],
        0.0,
        [0.0, 0.0, -0.0423912861602253],
    );
    let b = (
        234.59931753707707,
        [
            -0.27622231677607617,
            -0.8882956297067838,
            -0.8639295365294287,
        ],
        0.3224585654340306,
        [0.0, 0.0, 0.9040717213702609],
    );
    let c = (
        282.721725379015,
        [
            -0.18317862489283646,
            -0.8406924555752292,
            -0.6475631299802093,
        ],
        0.23733215803649452,
        [0.0, 0.0, -0.7171403805290403],
    );
    ramming_case(a, b, c, 3.5256352053698676);
}

/// A fourth case the property test found: three deputies ramming each
/// other came closer than 10 m, until a latched deputy counted as
/// non-cooperative in this harness too (as flight software counts it) and
/// handed the shared condition over to its neighbours.
#[test]
fn three_deputies_ramming_pass_clear_of_each_other() {
    let a = (
        267.8586150511218,
        [
            -0.5371591292038606,
            -0.7442914275527909,
            -0.5430060822188546,
        ],
        0.335365521798448,
        [
            0.33937414192171905,
            -0.16281524810362025,
            0.03522227436984392,
        ],
    );
    let b = (
        151.27317429669648,
        [0.6648705686886748, 0.6242422882362599, -0.7727762150669399],
        0.12935520277646806,
        [-0.3494316437981996, 0.9964729554939693, 0.22808317842743117],
    );
    let c = (
        84.89380762456807,
        [
            0.3448515213396751,
            -0.36878259801960106,
            -0.9147387786107859,
        ],
        0.014572500815394459,
        [
            -0.8328566589887733,
            -0.8720531567609575,
            0.29910814281625636,
        ],
    );
    ramming_case(a, b, c, 0.11491574176460086);
}

/// One found three-deputy ramming case, re-flown (seed 0).
fn ramming_case(a: Draw, b: Draw, c: Draw, theta0: f64) {
    check("multi", Primary::TowardNeighbor, vec![a, b, c], theta0, 0).unwrap();
}

type Draw = (f64, [f64; 3], f64, [f64; 3]);

/// A fifth case the property test found (at the suite's fixed seed): a
/// latched deputy spent its last fuel on the shared deputy condition with
/// neighbours that still counted on it, and coasted 8.1 m from the chief.
#[test]
fn three_deputies_ramming_pass_clear_of_the_chief() {
    let a = (
        54.585922657444875,
        [
            -0.00623228536787396,
            0.8552933926613462,
            -0.06683199455482627,
        ],
        0.1843637940402481,
        [
            0.7028222666691484,
            -0.26974800700346063,
            -0.26479229257804376,
        ],
    );
    let b = (
        192.8881103596099,
        [
            0.09147909222076471,
            -0.36746316826603503,
            0.4737667710387861,
        ],
        0.3105514556761349,
        [
            -0.16259545316380605,
            0.03328532890884042,
            0.3594102646726498,
        ],
    );
    let c = (
        143.60275389981246,
        [0.26596988140564026, -0.446246206417583, -0.5618698761878539],
        0.3291788963612065,
        [
            0.19987096010677635,
            0.03993813354998054,
            -0.28617124425380513,
        ],
    );
    ramming_case(a, b, c, 0.25953028351034363);
}

/// A sixth case (found once latched neighbours counted as
/// non-cooperative): a latched deputy's share of the condition with a
/// cooperating rammer ate its reserve tick by tick over 2000 s; out of
/// fuel, it coasted 6.9 m from the chief. Handing the share over fixed it.
#[test]
fn a_latched_deputy_does_not_spend_its_reserve_on_a_cooperating_rammer() {
    let a = (
        82.27419361962187,
        [0.7730289570932759, 0.7979021320549573, -0.8547743695391301],
        0.3488422860730529,
        [
            -0.41041203177887353,
            0.16133445128780693,
            0.22024690207067654,
        ],
    );
    let b = (
        147.2832304467813,
        [
            -0.41494215437727056,
            0.5655416318674061,
            -0.17956536072889445,
        ],
        0.11989343598491299,
        [
            0.11640233086651082,
            -0.10980494439896767,
            0.3286247364638128,
        ],
    );
    let c = (
        189.3661702428367,
        [
            -0.9505097556577305,
            -0.23467699663588654,
            0.9895137759355589,
        ],
        0.19614173284264017,
        [0.7238374246464997, 0.27087537767266195, -0.6593785046378038],
    );
    ramming_case(a, b, c, 2.760986691207996);
}

/// A seventh case (found once the braking root was smoothed at the
/// boundary): past the handover a latched deputy flew its parking burn
/// (1 N for 9 s) at a cooperating neighbour 10.5 m away, which counted it
/// as coasting; they closed to 9.6 m. Its thrust now keeps the
/// non-cooperative barrier's L_g h·u ≥ −α(h).
#[test]
fn a_latched_deputy_s_parking_burn_does_not_close_on_a_neighbour_counting_on_its_coast() {
    let a = (
        253.60614109186474,
        [0.16458221092715034, 0.4368308093023543, 0.8474637255986377],
        0.04717686917160302,
        [-0.3636327792811549, -0.0325712043120731, 0.2214309788737944],
    );
    let b = (
        90.62141148898979,
        [0.7022929302546244, 0.7272455567309262, 0.8227591168759933],
        0.347280463745999,
        [
            0.7199185291272819,
            -0.3030990975452785,
            0.017583196224798345,
        ],
    );
    let c = (
        221.94919500219245,
        [0.5522042459685278, 0.5594518486279016, 0.4303807118817602],
        0.2681162206327618,
        [
            0.6848831751250704,
            -0.13267267914244793,
            -0.8981796820794679,
        ],
    );
    ramming_case(a, b, c, 2.6278063981542883);
}
